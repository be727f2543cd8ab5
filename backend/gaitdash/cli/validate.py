"""``gaitdash validate``: placeholder until it is written (issue 3)."""


def register(sub) -> None:
    """Add this module's commands to the ``gaitdash`` parser."""
