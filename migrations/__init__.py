"""Marks this folder as the package ``gaitdash.migrations``: the Alembic scripts ship as its
package data.

The folder stays at the top of the repository; ``pyproject.toml`` maps it into the package
(``package-dir``) and ``gaitdash.storage.migrate`` finds it with :mod:`importlib.resources`.
The migration scripts never import gaitdash (nor this module).
"""
