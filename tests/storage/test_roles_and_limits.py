"""One definition each: the account roles (storage/roles.py) and the text length limits
(storage/limits.py) are what the column types, the API's schemas and the CLI use."""

from __future__ import annotations

import pytest
from gaitdash.storage import limits
from gaitdash.storage.models import Calibration, Patient, User
from gaitdash.storage.roles import ADMIN, CLINICIAN, USER_ROLES


def test_the_roles_are_defined_once():
    from gaitdash.api.schemas import UserIn
    from gaitdash.cli import build_parser

    assert USER_ROLES == ("admin", "clinician") and {ADMIN, CLINICIAN} == set(USER_ROLES)
    schema = UserIn.model_json_schema()["properties"]["role"]
    assert tuple(schema["enum"]) == USER_ROLES and schema["default"] == CLINICIAN
    check = next(c for c in User.__table__.constraints if c.name and "role" in str(c.name))
    assert all(repr(r) in str(check.sqltext) for r in USER_ROLES)
    assert User.__table__.c.role.default.arg == CLINICIAN
    args = build_parser().parse_args(["users", "add", "ann"])
    assert args.role == CLINICIAN
    with pytest.raises(SystemExit):
        build_parser().parse_args(["users", "add", "ann", "--role", "viewer"])


@pytest.mark.parametrize(
    ("column", "limit"),
    [
        (User.__table__.c.username, limits.USERNAME),
        (User.__table__.c.password_hash, limits.PASSWORD_HASH),
        (Patient.__table__.c.name, limits.PATIENT_NAME),
        (Patient.__table__.c.name_folded, limits.PATIENT_NAME),
        (Patient.__table__.c.identifier, limits.IDENTIFIER),
        (Patient.__table__.c.sex, limits.SEX),
        (Calibration.__table__.c.decided_by, limits.USERNAME),
    ],
)
def test_column_lengths_are_the_limits(column, limit):
    assert column.type.length == limit


def test_the_password_limits_are_the_same_in_the_schema_and_the_hasher():
    from gaitdash.api.schemas import UserIn
    from gaitdash.services.errors import InvalidInput
    from gaitdash.services.security import hash_password

    pw = UserIn.model_json_schema()["properties"]["password"]
    assert (pw["minLength"], pw["maxLength"]) == (limits.PASSWORD_MIN, limits.PASSWORD)
    with pytest.raises(InvalidInput, match=f"at least {limits.PASSWORD_MIN} characters"):
        hash_password("x" * (limits.PASSWORD_MIN - 1))
    assert len(hash_password("x" * limits.PASSWORD)) <= limits.PASSWORD_HASH
