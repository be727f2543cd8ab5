"""Marks this folder as the package ``gaitdash.frontend``: the UI ships as its package data.

The folder stays at the top of the repository; ``pyproject.toml`` maps it into the package
(``package-dir``) and ``gaitdash.api.app`` finds it with :mod:`importlib.resources`.
"""
