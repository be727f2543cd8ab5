"""A torn or damaged spill record never corrupts recovery.

Every record carries its lengths and a CRC-32: a record cut short (the disk filled, the
server was killed) or damaged is skipped with a log line saying how many samples it held,
and the records after it still merge. A write that fails part-way is cut back off the
file (checked with a real full-file error: RLIMIT_FSIZE). The spill file is removed only
after its merge, damaged bytes are kept beside it, and a merge that fails keeps the file."""

from __future__ import annotations

import logging
import resource
import signal

import numpy as np
import pytest
from gaitdash.services.trial_writer import (
    Chunk,
    append_spill,
    read_spill,
    read_spill_file,
    recover_spilled,
)

SENSORS = ["pelvis", "right_foot"]
N = 100  # samples per chunk: one second at 100 Hz


def _chunk(seq: int, rng) -> Chunk:
    t = seq + np.arange(N) / 100.0
    q = {s: rng.normal(size=(N, 4)) for s in SENSORS}
    q = {s: v / np.linalg.norm(v, axis=1, keepdims=True) for s, v in q.items()}
    g = {s: rng.normal(size=(N, 3)) for s in SENSORS}
    return Chunk(seq, t, q, gyro=g, acc={s: rng.normal(size=(N, 3)) for s in SENSORS})


def _same(a: Chunk, b: Chunk) -> bool:
    return (
        a.seq == b.seq
        and np.array_equal(a.time_s, b.time_s)
        and all(np.array_equal(a.quats[s], b.quats[s]) for s in SENSORS)
        and all(np.array_equal(a.gyro[s], b.gyro[s]) for s in SENSORS)
    )


def test_a_torn_record_between_complete_ones_is_skipped_and_the_rest_read(tmp_path, caplog):
    rng = np.random.default_rng(0)
    path = tmp_path / "trial-1.chunks"
    chunks = [_chunk(k, rng) for k in range(6)]
    for c in chunks[:3]:
        append_spill(path, 1, SENSORS, c)
    size = path.stat().st_size
    append_spill(path, 1, SENSORS, chunks[3])
    data = path.read_bytes()
    path.write_bytes(data[: size + (len(data) - size) // 2])  # record 4 torn half-way
    for c in chunks[4:]:
        append_spill(path, 1, SENSORS, c)  # the disk had room again
    with caplog.at_level(logging.WARNING):
        found = read_spill_file(path)
    assert [c.seq for _, _, c in found.records] == [0, 1, 2, 4, 5]
    for (_, _, got), want in zip(found.records, chunks[:3] + chunks[4:], strict=True):
        assert _same(got, want)
    assert [n for _, _, n in found.damaged] == [N]
    assert any(f"holding {N} samples" in r.getMessage() for r in caplog.records)


def test_a_damaged_byte_fails_the_checksum(tmp_path):
    rng = np.random.default_rng(1)
    path = tmp_path / "trial-2.chunks"
    chunks = [_chunk(k, rng) for k in range(3)]
    for c in chunks:
        append_spill(path, 2, SENSORS, c)
    data = bytearray(path.read_bytes())
    one = len(data) // 3
    data[one + one // 2] ^= 0x40  # a quaternion byte of the second record
    path.write_bytes(bytes(data))
    got = list(read_spill(path))
    assert [c.seq for _, _, c in got] == [0, 2]
    for _, _, c in got:  # nothing corrupted gets through
        for s in SENSORS:
            assert np.allclose(np.linalg.norm(c.quats[s], axis=1), 1.0)


def test_a_write_that_fills_the_disk_leaves_no_torn_record(tmp_path):
    """A real EFBIG: the file size limit (RLIMIT_FSIZE) makes the write fail part-way."""
    rng = np.random.default_rng(2)
    path = tmp_path / "trial-3.chunks"
    chunks = [_chunk(k, rng) for k in range(4)]
    append_spill(path, 3, SENSORS, chunks[0])
    size = path.stat().st_size
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        resource.setrlimit(resource.RLIMIT_FSIZE, (size + size // 2, hard))
        with pytest.raises(OSError):
            append_spill(path, 3, SENSORS, chunks[1])
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old)
    assert path.stat().st_size == size  # cut back: no half record left
    for c in chunks[2:]:
        append_spill(path, 3, SENSORS, c)
    found = read_spill_file(path)
    assert [c.seq for _, _, c in found.records] == [0, 2, 3] and not found.damaged


class _Store:
    def __init__(self, fail_at=None):
        self.fail_at = fail_at
        self.stored: dict[tuple[int, int], Chunk] = {}

    def append_trial_chunk(self, trial_id, seq, chunk):
        if self.fail_at is not None and len(self.stored) == self.fail_at:
            raise OSError("database or disk is full")
        if (trial_id, seq) in self.stored:
            return 0
        self.stored[(trial_id, seq)] = chunk
        return 1


def test_recovery_keeps_the_file_until_merged_and_the_damaged_bytes_beside_it(tmp_path):
    rng = np.random.default_rng(3)
    spill = tmp_path / "spill"
    path = spill / "trial-4.chunks"
    chunks = [_chunk(k, rng) for k in range(5)]
    for c in chunks[:2]:
        append_spill(path, 4, SENSORS, c)
    with open(path, "ab") as f:
        f.write(b"GDC2" + b"\x00" * 300)  # a torn record
    for c in chunks[2:]:
        append_spill(path, 4, SENSORS, c)
    failing = _Store(fail_at=2)
    assert recover_spilled(failing, spill) == {4: 2}
    assert path.exists()  # the merge failed part-way: the file stays whole
    failing.fail_at = None  # the database takes writes again: the rest merges, once each
    assert recover_spilled(failing, spill) == {4: 3}
    assert sorted(seq for _, seq in failing.stored) == [0, 1, 2, 3, 4]
    for (_, seq), got in failing.stored.items():
        assert _same(got, chunks[seq])
    assert not path.exists()
    damaged = spill / "trial-4.chunks.damaged"
    assert damaged.read_bytes() == b"GDC2" + b"\x00" * 300
