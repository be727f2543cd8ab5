"""Gait simulator (being split into modules; for now all in :mod:`.patterns`)."""

from .patterns import *  # noqa: F403
