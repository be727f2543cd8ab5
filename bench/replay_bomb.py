"""Peak memory of opening a replay of a gzip bomb on the server.

``python bench/replay_bomb.py [inflated MB]`` writes a recording whose ``.csv.gz`` inflates
to that many MB (default 1000), then asks for a replay device of it as the server does
(``server_device_options`` then ``create_device``) and prints the outcome and the process's
peak resident memory. Without a limit the whole file inflated in memory; with the server's
limit (``max_inflated_bytes``, 128 MB by default) it stops at the limit.
"""

from __future__ import annotations

import gzip
import resource
import sys
import tempfile
import time
from pathlib import Path

from gaitdash.api.device_options import server_device_options
from gaitdash.config import Settings
from gaitdash.devices.base import DeviceError
from gaitdash.devices.registry import create_device


def main() -> None:
    inflated_mb = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(data_dir=Path(tmp))
        settings.recordings_dir.mkdir(parents=True, exist_ok=True)
        head = b"time,pelvis_qw,pelvis_qx,pelvis_qy,pelvis_qz\n"
        row = b"0.0,1.0,0.0,0.0,0.0\n"
        n = inflated_mb * 1_000_000 // len(row)
        bomb = settings.recordings_dir / "bomb.csv.gz"
        with gzip.open(bomb, "wb", compresslevel=9) as f:
            f.write(head)
            chunk = row * 50_000
            for _ in range(n // 50_000):
                f.write(chunk)
        before_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        t0 = time.perf_counter()
        try:
            options = server_device_options(settings, "replay", {"recording": "bomb.csv.gz"})
            create_device("replay", **options)
            outcome = "opened"
        except DeviceError as exc:
            outcome = f"refused: {exc}"
        took = time.perf_counter() - t0
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"gzip bomb: {bomb.stat().st_size / 1e6:.1f} MB on disk, {inflated_mb} MB inflated")
        print(f"outcome: {outcome}")
        print(f"time: {took:.2f} s; peak RSS {before_mb:.0f} MB before -> {peak_mb:.0f} MB")


if __name__ == "__main__":
    main()
