"""The roles of a user account, defined once (no imports: the CLI's parser reads it too).

An ``admin`` also manages the accounts; a ``clinician`` works with patients and sessions.
The ``users.role`` column check, the API's schemas and checks and ``gaitdash users add``
all use these names.
"""

from __future__ import annotations

from typing import Literal, get_args

Role = Literal["admin", "clinician"]
USER_ROLES: tuple[Role, ...] = get_args(Role)
ADMIN: Role = "admin"
CLINICIAN: Role = "clinician"  #: a new account's role unless told otherwise
