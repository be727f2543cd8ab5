"""numpy <-> BLOB: exact round trips (empty arrays included), little-endian, never pickle."""

from __future__ import annotations

import io

import numpy as np
import pytest
from gaitdash.storage.arrays import from_blob, to_blob
from gaitdash.storage.errors import StorageError
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp


@pytest.mark.parametrize(
    "array",
    [
        np.arange(10, dtype=np.float64) / 3,
        np.random.default_rng(0).standard_normal((50, 7, 4)),
        np.random.default_rng(1).standard_normal((5, 4)).astype(np.float32),
        np.array([-3, 0, 7], dtype=np.int16),
        np.array([0, 255], dtype=np.uint8),
        np.array([True, False]),
        np.array([1 + 2j]),
        np.float64(np.pi),  # 0-d
        np.empty(0),  # empty
        np.empty((0, 7, 4)),  # empty with a shape
        np.empty((3, 0), dtype=np.int32),
        np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324]),
    ],
    ids=lambda a: f"{np.asarray(a).dtype}{np.asarray(a).shape}",
)
def test_round_trip_is_exact(array):
    back = from_blob(to_blob(array))
    array = np.asarray(array)
    assert back.dtype == array.dtype.newbyteorder("<") or back.dtype == array.dtype
    assert back.shape == array.shape
    assert back.tobytes() == array.astype(back.dtype).tobytes()  # bit for bit (NaN, -0.0)
    assert back.flags.writeable


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(
        dtype=st.sampled_from([np.float64, np.float32, np.int64, np.uint16]),
        shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6),
    )
)
def test_round_trip_property(array):
    back = from_blob(to_blob(array))
    assert back.shape == array.shape and back.dtype == array.dtype
    assert back.tobytes() == array.tobytes()


def test_big_endian_and_non_contiguous_input_is_stored_little_endian_c_order():
    a = np.arange(12, dtype=">f8").reshape(3, 4).T  # big-endian, Fortran-ordered view
    blob = to_blob(a)
    back = from_blob(blob)
    assert back.dtype.str == "<f8"
    assert back.flags.c_contiguous
    np.testing.assert_array_equal(back, a)
    header = blob[:128]
    assert b"'descr': '<f8'" in header and b"'fortran_order': False" in header


def test_blob_is_a_standard_npy_file():
    a = np.random.default_rng(2).standard_normal((4, 7, 4))
    np.testing.assert_array_equal(np.load(io.BytesIO(to_blob(a)), allow_pickle=False), a)


@pytest.mark.parametrize("bad", [np.array(["text"]), np.array([{"a": 1}], dtype=object)])
def test_non_numeric_arrays_are_refused(bad):
    with pytest.raises(TypeError, match="numeric"):
        to_blob(bad)


def test_a_pickled_blob_is_never_unpickled():
    buf = io.BytesIO()
    np.save(buf, np.array([{"evil": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(StorageError, match="damaged"):
        from_blob(buf.getvalue())


@pytest.mark.parametrize(
    "mangle",
    [
        lambda b: b[:-5],  # truncated data
        lambda b: b + b"\x00\x00",  # trailing bytes
        lambda b: b"not an array at all",
        lambda b: b"",
    ],
)
def test_damaged_blobs_raise_storage_error(mangle):
    with pytest.raises(StorageError):
        from_blob(mangle(to_blob(np.arange(8.0))))


def test_memoryview_input_is_accepted():  # what some PostgreSQL drivers return for BYTEA
    a = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(from_blob(memoryview(to_blob(a))), a)


def test_npy_version_2_and_fortran_order_written_by_numpy_are_read():
    a = np.asfortranarray(np.arange(24.0).reshape(2, 3, 4))
    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, version=(2, 0), allow_pickle=False)
    back = from_blob(buf.getvalue())
    np.testing.assert_array_equal(back, a)
    assert back.flags.writeable
