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

Every name the single module ``repositories.py`` had is still importable from here: the
repositories and ``Samples`` (``__all__``), the private helpers above, and the names it had
in scope only through its own imports (models, errors, numpy, SQLAlchemy and typing names;
nothing in gaitdash imports those from here: import them from where they live).
"""

from __future__ import annotations

from collections.abc import Callable as Callable
from collections.abc import Iterable as Iterable
from collections.abc import Iterator as Iterator
from collections.abc import Mapping as Mapping
from collections.abc import Sequence as Sequence
from datetime import datetime as datetime
from typing import Any as Any
from typing import Literal as Literal
from typing import TypeVar as TypeVar
from typing import overload as overload

import numpy as np  # noqa: F401
from sqlalchemy import and_ as and_
from sqlalchemy import func as func
from sqlalchemy import or_ as or_
from sqlalchemy import select as select
from sqlalchemy import update as update
from sqlalchemy.exc import IntegrityError as IntegrityError
from sqlalchemy.orm import Session as OrmSession  # noqa: F401

from .. import limits as limits
from ..arrays import from_blob as from_blob
from ..arrays import to_blob as to_blob
from ..errors import DuplicateIdentifier as DuplicateIdentifier
from ..errors import DuplicateUsername as DuplicateUsername
from ..errors import InvalidSamples as InvalidSamples
from ..errors import InvalidState as InvalidState
from ..errors import InvalidValue as InvalidValue
from ..errors import NotFound as NotFound
from ..errors import StorageError as StorageError
from ..models import AFFECTED_SIDES as AFFECTED_SIDES
from ..models import CALIBRATION_DECISIONS as CALIBRATION_DECISIONS
from ..models import CALIBRATION_VERDICTS as CALIBRATION_VERDICTS
from ..models import USER_ROLES as USER_ROLES
from ..models import Analysis as Analysis
from ..models import AnalysisCycle as AnalysisCycle
from ..models import AuditLog as AuditLog
from ..models import Base as Base
from ..models import Calibration as Calibration
from ..models import ClinicSession as ClinicSession
from ..models import Patient as Patient
from ..models import SampleChunk as SampleChunk
from ..models import Trial as Trial
from ..models import User as User
from ..types import jsonable as jsonable
from ..types import utcnow as utcnow
from .analyses import AnalysisRepo
from .audit import AuditRepo
from .base import M as M
from .base import _aware as _aware
from .base import _choice as _choice
from .base import _id_list as _id_list
from .base import _json as _json
from .base import _placement as _placement
from .base import _positive as _positive
from .base import _Repo as _Repo
from .base import _text as _text
from .calibrations import CalibrationRepo
from .patients import _PATIENT_FIELDS as _PATIENT_FIELDS
from .patients import PatientRepo
from .samples import RAW_SIGNALS, Samples
from .samples import _check_chunk as _check_chunk
from .samples import _ChunkStore as _ChunkStore
from .samples import _raw_blob as _raw_blob
from .sessions import _SESSION_FIELDS as _SESSION_FIELDS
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
