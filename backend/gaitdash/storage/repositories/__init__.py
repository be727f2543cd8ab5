"""One repository per aggregate. Repositories own every query; they never commit.

Each repository wraps the ``sqlalchemy.orm.Session`` of the current unit of work
(``with unit_of_work(factory) as s: PatientRepo(s).create(...)``). Methods that create rows
flush so that the new id is known; nothing is committed until the unit of work ends.

Conventions:

- ``get(id)`` returns the row or ``None``; ``require(id)`` returns it or raises ``NotFound``.
- Uniqueness (usernames, patient identifiers) surfaces as ``DuplicateUsername`` /
  ``DuplicateIdentifier`` (both ``Conflict``), never as a bare ``IntegrityError``: the insert
  or update runs inside a SAVEPOINT, so the rest of the unit of work stays usable after one.
- Bad values (unknown choice, empty name, naive datetime) raise ``InvalidValue``; malformed
  sample chunks ``InvalidSamples``; changes the row's state does not allow ``InvalidState``.
- Timestamps given to a repository must be timezone-aware; they are stored in UTC.
- JSON values may contain numpy arrays and scalars; non-finite floats are stored as null.

Modules (each imports only ``base``, ``samples`` and the rest of ``gaitdash.storage``):

- ``base``: ``_Repo`` (the base class: ``_require``, ``_unique_write``) and the shared
  validators (``_aware``, ``_choice``, ``_text``, ``_positive``, ``_placement``, ``_id_list``,
  ``_json``).
- ``samples``: ``Samples``, ``RAW_SIGNALS`` and ``_ChunkStore``, the sample-chunk store of
  trials and calibrations (``_check_chunk``, ``_raw_blob``).
- ``users``: ``UserRepo``; ``patients``: ``PatientRepo``; ``sessions``: ``SessionRepo``;
  ``calibrations``: ``CalibrationRepo``; ``trials``: ``TrialRepo``; ``analyses``:
  ``AnalysisRepo`` (and the analyses' cycles); ``audit``: ``AuditRepo``.

Import the repositories and ``Samples`` from here (``__all__``), not from the modules.
"""

from __future__ import annotations

from .analyses import AnalysisRepo
from .audit import AuditRepo
from .calibrations import CalibrationRepo
from .patients import PatientRepo
from .samples import RAW_SIGNALS, Samples
from .sessions import SessionRepo
from .trials import TrialRepo
from .users import UserRepo

__all__ = [
    "RAW_SIGNALS",
    "AnalysisRepo",
    "AuditRepo",
    "CalibrationRepo",
    "PatientRepo",
    "Samples",
    "SessionRepo",
    "TrialRepo",
    "UserRepo",
]
