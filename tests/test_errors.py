"""One error hierarchy: every layer's errors are GaitdashErrors, and the API answers each
with the status and kind its class declares, in the one error shape."""

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from gaitdash.api.errors import install
from gaitdash.core.errors import CalibrationError, CoreError, RecordingError
from gaitdash.devices.base import DeviceConfigError, DeviceError
from gaitdash.errors import GaitdashError
from gaitdash.services import errors as se
from gaitdash.storage import errors as storage

CASES = [
    (RecordingError("line 3: the time does not increase"), 422, "unprocessable", True),
    (CalibrationError("the pelvis sensor moved"), 422, "unprocessable", True),
    (DeviceConfigError("unknown option 'baud'"), 400, "device_error", True),
    (se.InvalidInput("calibration must look like START:END"), 400, "invalid_input", True),
    (se.Unauthorized("log in first"), 401, "unauthorized", True),
    (se.Forbidden("administrators only"), 403, "forbidden", True),
    (se.NotFound("no such trial"), 404, "not_found", True),
    (se.Conflict("calibrate first"), 409, "conflict", True),
    (se.TooManyRequests("too many attempts"), 429, "too_many_requests", True),
    (se.StorageUnavailable("the disk is full"), 503, "storage_unavailable", True),
    (storage.NotFound("trial", 7), 404, "not_found", True),
    (storage.DuplicateIdentifier("identifier MRN-1 is taken"), 409, "conflict", True),
    (storage.InvalidSamples("chunk 3 comes after chunk 4"), 400, "invalid_input", True),
    (storage.ReadOnlySession("secret internals"), 500, "storage_error", False),
]


@pytest.mark.parametrize(("exc", "status", "kind", "public"), CASES)
def test_every_layer_maps_once(exc, status, kind, public):
    assert isinstance(exc, GaitdashError)
    app = FastAPI()
    install(app)

    @app.get("/boom")
    def boom():
        raise exc

    r = TestClient(app, raise_server_exceptions=False).get("/boom")
    assert r.status_code == status
    body = r.json()
    assert body["error"] == kind
    if public:
        assert body["detail"] == str(exc)
    else:
        assert "secret" not in body["detail"] and "logged" in body["detail"]
    assert (r.headers.get("WWW-Authenticate") == "Bearer") == (status == 401)


def test_the_bases():
    assert issubclass(CoreError, GaitdashError) and issubclass(DeviceError, GaitdashError)
    assert issubclass(se.ServiceError, GaitdashError)
    assert issubclass(storage.StorageError, GaitdashError)


def test_one_not_found_and_one_conflict_for_every_layer():
    assert se.NotFound is storage.NotFound and se.Conflict is storage.Conflict
    assert storage.NotFound("trial", 7).entity_id == 7 and str(se.NotFound("gone")) == "gone"
    # a storage conflict stays a StorageError and is still answered in its own words
    dup = storage.DuplicateUsername("username 'ann' is taken")
    assert isinstance(dup, storage.StorageError) and isinstance(dup, se.Conflict) and dup.public
