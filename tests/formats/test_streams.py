"""The format readers and writers take file objects (binary or text) as well as paths: the
same bytes are written, the same recording is read, and messages name the file the same way."""

from __future__ import annotations

import gzip
import io

import numpy as np
import pytest
from gaitdash.core.errors import RecordingError
from gaitdash.core.recording import Recording
from gaitdash.core.segments import SENSORS
from gaitdash.formats.exports import csv_bytes
from gaitdash.formats.opensim import read_opensim_sto, write_opensim_sto
from gaitdash.formats.recording_csv import read_recording, write_recording
from gaitdash.formats.table import write_table


def _recording(n=120, seed=3) -> Recording:
    rng = np.random.default_rng(seed)
    q = {s: rng.normal(size=(n, 4)) for s in SENSORS}
    q = {s: v / np.linalg.norm(v, axis=1, keepdims=True) for s, v in q.items()}
    return Recording(np.arange(n) / 100.0, q, {"marker": rng.normal(size=n)}, {"subject": "x"})


def _same(a: Recording, b: Recording) -> None:
    np.testing.assert_array_equal(a.time_s, b.time_s)
    assert a.quaternions.keys() == b.quaternions.keys()
    for s in a.quaternions:
        np.testing.assert_array_equal(a.quaternions[s], b.quaternions[s])
    assert a.metadata == b.metadata


def test_recording_written_to_a_file_object_is_the_file(tmp_path):
    rec = _recording()
    write_recording(tmp_path / "r.csv", rec, comments={"trial": 4})
    on_disk = (tmp_path / "r.csv").read_bytes()
    binary, text = io.BytesIO(), io.StringIO()
    write_recording(binary, rec, comments={"trial": 4})
    write_recording(text, rec, comments={"trial": 4})
    assert binary.getvalue() == on_disk
    assert text.getvalue() == on_disk.decode("utf-8")
    assert list(tmp_path.iterdir()) == [tmp_path / "r.csv"]  # no temporary file left


def test_recording_read_from_file_objects_as_from_the_path(tmp_path):
    path = tmp_path / "r.csv"
    write_recording(path, _recording())
    want = read_recording(path)
    _same(read_recording(io.BytesIO(path.read_bytes())), want)
    _same(read_recording(io.StringIO(path.read_text())), want)
    with open(path, "rb") as f:
        _same(read_recording(f), want)
    _same(read_recording(io.BytesIO(gzip.compress(path.read_bytes()))), want)


def test_messages_name_a_file_object_like_a_path(tmp_path):
    (tmp_path / "rec.csv").write_bytes(b"")
    with pytest.raises(RecordingError, match=r"^rec\.csv is empty$"):
        read_recording(tmp_path / "rec.csv")
    with open(tmp_path / "rec.csv", "rb") as f, pytest.raises(RecordingError) as info:
        read_recording(f)
    assert str(info.value) == "rec.csv is empty"
    with pytest.raises(RecordingError) as info:
        read_recording(io.BytesIO(b""), name="upload.csv")
    assert str(info.value) == "upload.csv is empty"
    with pytest.raises(RecordingError) as info:
        read_recording(io.BytesIO(b"\x1f\x8bnot gzip"), name="upload.csv")
    assert str(info.value) == "upload.csv is a damaged or incomplete compressed (.gz) file"
    with pytest.raises(RecordingError) as info:
        read_recording(io.BytesIO(b"PK\x03\x04\x00\x00"))
    assert str(info.value) == (
        "the file is not a text CSV file (it looks like a spreadsheet or zip archive); "
        "export the recording as CSV"
    )


def test_table_written_to_a_file_object_is_the_file(tmp_path):
    columns = {"t": np.arange(5) / 3.0, "n": np.arange(5), "label": ["a", "b,c", "", "d", "é"]}
    write_table(tmp_path / "t.csv", columns, decimals=3)
    on_disk = (tmp_path / "t.csv").read_bytes()
    binary, text = io.BytesIO(), io.StringIO()
    write_table(binary, columns, decimals=3)
    write_table(text, columns, decimals=3)
    assert binary.getvalue() == on_disk
    assert text.getvalue() == on_disk.decode("utf-8")


def test_export_csv_fast_path_unchanged():
    data = csv_bytes({"trial": 1}, {"time_s": np.array([0.0, 0.5]), "n": [1, 2]}, {"time_s": 3})
    assert data == b"# trial: 1\ntime_s,n\n0.000,1\n0.500,2\n"


def test_opensim_table_through_file_objects(tmp_path):
    rec = _recording(n=40)
    write_opensim_sto(tmp_path / "o.sto", rec)
    on_disk = (tmp_path / "o.sto").read_bytes()
    buf = io.BytesIO()
    write_opensim_sto(buf, rec)
    assert buf.getvalue() == on_disk
    want = read_opensim_sto(tmp_path / "o.sto").recording
    _same(read_opensim_sto(io.BytesIO(on_disk)).recording, want)
    _same(read_opensim_sto(io.StringIO(on_disk.decode())).recording, want)
    with pytest.raises(RecordingError) as info:
        read_opensim_sto(io.BytesIO(b"no header\n"), name="o.sto")
    assert str(info.value) == "o.sto is not an OpenSim table: no 'endheader' line"
