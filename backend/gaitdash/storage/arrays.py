"""numpy arrays <-> BLOBs, without pickle.

A BLOB is an ``.npy`` file (numpy's documented format, version 1.0): a magic string, a small
header giving the dtype, the shape and the memory order, then the raw data. We always write
little-endian, C-ordered numeric data, so the bytes are the same on every machine, any numpy
can read them (``np.load(io.BytesIO(blob), allow_pickle=False)``), and reading never runs
pickle. The header costs about 128 bytes per array, which is nothing next to a one-second
chunk of samples (7 sensors x 4 x 8 bytes x 100 Hz = 22 kB).
"""

from __future__ import annotations

import functools
import io
import math

import numpy as np

from .errors import StorageError

#: numpy kinds that may be stored: bool, signed and unsigned integers, floats, complex.
_ALLOWED_KINDS = frozenset("biufc")


def to_blob(array: np.ndarray) -> bytes:
    """The bytes of ``array`` (any numeric dtype and shape, empty included)."""
    arr = np.asarray(array)
    if arr.dtype.kind not in _ALLOWED_KINDS:
        raise TypeError(f"only numeric arrays can be stored, not dtype {arr.dtype}")
    if arr.dtype.byteorder not in ("<", "|"):  # '=' native or '>' big-endian
        arr = arr.astype(arr.dtype.newbyteorder("<"))
    if not arr.flags.c_contiguous:
        arr = arr.copy(order="C")  # not ascontiguousarray: it turns 0-d arrays into 1-d
    buf = io.BytesIO()
    np.lib.format.write_array(buf, arr, version=(1, 0), allow_pickle=False)
    return buf.getvalue()


def from_blob(blob: bytes | bytearray | memoryview) -> np.ndarray:
    """The array stored by ``to_blob`` (a new, writeable array with the recorded dtype and shape).

    Any ``.npy`` of version 1.0 or 2.0 without Python objects is accepted; the header is parsed by
    numpy (cached, since every chunk of a trial has the same header) and the data must be
    exactly as long as the header says.
    """
    data = memoryview(blob).cast("B")
    if len(data) < 10 or bytes(data[:6]) != _MAGIC:
        raise StorageError("stored array is damaged: not an .npy blob")
    major = data[6]
    if major not in (1, 2):
        raise StorageError(f"stored array is damaged: unknown .npy version {major}")
    len_size = 2 if major == 1 else 4  # the header length field: uint16 (1.0) or uint32 (2.0)
    start = 8 + len_size + int.from_bytes(data[8 : 8 + len_size], "little")
    if len(data) < 8 + len_size or start > len(data):
        raise StorageError("stored array is damaged: truncated header")
    shape, fortran_order, dtype = _header(bytes(data[6:start]))
    count = math.prod(shape)
    body = data[start:]
    if len(body) != count * dtype.itemsize:
        raise StorageError(
            f"stored array is damaged: {len(body)} data bytes for shape {shape} "
            f"of {dtype} ({count * dtype.itemsize} expected)"
        )
    flat = np.frombuffer(body, dtype=dtype, count=count) if count else np.empty(0, dtype)
    return flat.reshape(shape, order="F" if fortran_order else "C").copy(order="K")


_MAGIC = b"\x93NUMPY"


@functools.lru_cache(maxsize=512)
def _header(version_and_header: bytes) -> tuple[tuple[int, ...], bool, np.dtype]:
    major = version_and_header[0]
    fp = io.BytesIO(version_and_header[2:])
    try:
        if major == 1:
            shape, fortran_order, dtype = np.lib.format.read_array_header_1_0(fp)
        else:
            shape, fortran_order, dtype = np.lib.format.read_array_header_2_0(fp)
    except ValueError as exc:
        raise StorageError(f"stored array is damaged: {exc}") from exc
    if dtype.hasobject or dtype.kind not in _ALLOWED_KINDS:
        raise StorageError(f"stored array is damaged: non-numeric dtype {dtype} (never unpickled)")
    return tuple(shape), bool(fortran_order), dtype
