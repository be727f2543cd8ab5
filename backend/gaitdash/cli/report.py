"""``gaitdash report``: placeholder until it is written (issue 6)."""


def register(sub) -> None:
    """Add this module's commands to the ``gaitdash`` parser."""
