"""The ``gaitdash`` command: thin wrappers over the core.

Every failure the user can cause ends in one line ``error: ...`` on standard error and a
non-zero exit status, never a traceback (set ``GAITDASH_DEBUG=1`` to see one).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.calibration import CALIBRATION_WINDOW_S
from ..core.errors import CoreError

EXIT_BAD_INPUT = 2
#: modules of this package that add commands: each has ``register(subparsers)`` and keeps
#: heavy imports inside its command functions, so ``gaitdash --help`` stays fast.
_COMMAND_MODULES: tuple[str, ...] = ("convert", "events", "validate", "server", "report")


class UsageError(Exception):
    """Bad command-line values."""


class Progress:
    """Stage messages on standard error, when it is a terminal or ``--progress`` is given."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        if self.enabled:
            print(
                f"[{time.perf_counter() - self.t0:6.2f} s] {message}", file=sys.stderr, flush=True
            )


def _window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise UsageError(
            f"--calibration must look like START:END in seconds, got '{text}'"
        ) from None
    if not (np.isfinite(a) and np.isfinite(b)) or b <= a or a < 0:
        raise UsageError(f"--calibration END must be after START (both >= 0 s), got '{text}'")
    return a, b


# --- analyze --------------------------------------------------------------------------------
def cmd_analyze(args) -> int:
    from ..core.analysis import AnalysisSettings, analyze
    from ..core.cycles import CycleSettings
    from ..formats.recording_csv import read_recording

    progress = Progress(args.progress or sys.stderr.isatty())
    window = _window(args.calibration)
    tic = time.perf_counter()
    rec = read_recording(args.recording)
    t_parse = time.perf_counter() - tic
    progress(
        f"read {rec.n_samples} samples of {len(rec.sensors)} sensors "
        f"({rec.duration_s:.1f} s at {rec.sampling_rate_hz:.0f} Hz)"
    )
    settings = AnalysisSettings(
        calibration_window_s=window,
        cycles=CycleSettings(trim_cycles=args.trim_cycles),
        reject_turns=not getattr(args, "keep_turns", False),
    )
    result = analyze(rec, settings)
    progress("calibrated, angles, events and cycles computed")
    tic = time.perf_counter()
    out = Path(args.out)
    from ..formats.results import write_analysis

    write_analysis(result, out)
    t_write = time.perf_counter() - tic
    progress(f"wrote results to {out}")
    from .strides import write_stride_file

    stride_line = write_stride_file(  # computed by the analysis (its "strides" stage)
        {s: r.strides for s, r in result.sides.items() if r.strides is not None},
        {s: r.strides_note for s, r in result.sides.items() if r.strides_note},
        {s: r.cycles for s, r in result.sides.items()},
        out,
    )
    if args.timings:
        print(stride_line)
        timings = {"parse": t_parse, **result.timings_s, "write": t_write}
        print(json.dumps({k: round(v, 4) for k, v in timings.items()}))
    else:
        from ..core.catalogue import parameter

        summary = result.summary()
        cad = parameter("cadence_steps_per_min")  # named and rounded as the catalogue says
        parts = [
            f"{s}: {d.cycles} cycles ({d.rejected_cycles} rejected), "
            f"{cad.label.lower()} "
            f"{d.cadence.mean if d.cadence.mean is not None else float('nan'):.{cad.decimals}f} "
            f"{cad.unit}"
            for s, d in summary.sides.items()
        ]
        print(f"analysed {args.recording}: " + "; ".join(parts) + f"; {len(summary.turns)} turns")
        print(f"results in {out.resolve()}")
        print(stride_line)
        for w in summary.warnings:  # e.g. swapped sensors (core/swaps.py)
            print(f"warning: {w}", file=sys.stderr)
    return 0


# --- simulate -------------------------------------------------------------------------------
def _simulation_settings(args):
    from ..lab.simulate import SimulationSettings

    sides = {"both": ("right", "left"), "right": ("right",), "left": ("left",)}[args.sides]
    if args.duration_s <= args.standing_s:
        raise UsageError("--duration-s must be longer than the standing calibration (--standing-s)")
    return SimulationSettings(
        duration_s=args.duration_s,
        sampling_rate_hz=args.sampling_rate_hz,
        standing_s=args.standing_s,
        preset=args.preset,
        stride_time_s=args.stride_time_s,
        stride_time_cv=args.stride_time_cv,
        sides=sides,
        mountings=args.mountings,
        noise_deg=args.noise_deg,
        heading_drift_deg_per_min=args.drift_deg_per_min,
        sign_flips=not args.no_sign_flips,
        seed=args.seed,
    )


def cmd_simulate(args) -> int:
    from ..formats.recording_csv import write_recording
    from ..lab.simulate import simulate_walk

    cfg = _simulation_settings(args)
    walk = simulate_walk(cfg)
    comments = {
        "source": "gaitdash simulate",
        "preset": cfg.preset,
        "seed": str(cfg.seed),
        "calibration_window_s": f"0:{cfg.standing_s:g}",
    }
    write_recording(args.out, walk.recording(imu=getattr(args, "imu", False)), comments=comments)
    if args.truth:
        from ..formats.results import write_truth

        write_truth(walk, Path(args.truth))
    print(
        f"wrote {walk.time_s.size} samples of {len(walk.quaternions)} sensors "
        f"({cfg.duration_s:g} s at {cfg.sampling_rate_hz:g} Hz, preset {cfg.preset}) to {args.out}"
    )
    return 0


def cmd_demo(args) -> int:
    """Simulate a patient walking, analyse it, and say where the results are."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rec = out / "recording.csv"
    sim_args = argparse.Namespace(**{**vars(args), "out": str(rec), "truth": str(out / "truth")})
    cmd_simulate(sim_args)
    ana_args = argparse.Namespace(
        recording=str(rec),
        out=str(out / "analysis"),
        calibration=f"0:{args.standing_s:g}",
        trim_cycles=0,
        progress=False,
        timings=False,
    )
    cmd_analyze(ana_args)
    print(
        f"open {out.resolve() / 'analysis' / 'summary.json'} for the parameters, "
        "cycles.csv for the mean ± SD curves; the simulator's truth is in "
        f"{out.resolve() / 'truth'}"
    )
    return 0


# --- parser ---------------------------------------------------------------------------------
def _add_simulation_options(p: argparse.ArgumentParser, duration: float) -> None:
    from ..lab.simulate import PRESETS

    p.add_argument("--duration-s", type=float, default=duration, help="length of the recording")
    p.add_argument(
        "--sampling-rate-hz",
        "--sample-rate-hz",  # its name before 0.2.0
        dest="sampling_rate_hz",
        type=float,
        default=100.0,
        help="samples per second per sensor (default 100)",
    )
    p.add_argument(
        "--standing-s",
        type=float,
        default=CALIBRATION_WINDOW_S,
        help="standing calibration at the start",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--preset", choices=PRESETS, default="normal")
    p.add_argument("--stride-time-s", type=float, default=None, help="default: the preset's")
    p.add_argument("--stride-time-cv", type=float, default=0.02)
    p.add_argument("--sides", choices=("both", "right", "left"), default="both")
    p.add_argument("--mountings", choices=("random", "paper", "identity"), default="random")
    p.add_argument("--noise-deg", type=float, default=0.2)
    p.add_argument("--drift-deg-per-min", type=float, default=0.5)
    p.add_argument("--no-sign-flips", action="store_true")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gaitdash", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"gaitdash {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("analyze", help="calibrate and analyse a recording CSV")
    p.add_argument("recording")
    p.add_argument("--out", required=True, help="folder for the result files")
    p.add_argument(
        "--calibration",
        default=f"0:{CALIBRATION_WINDOW_S:g}",
        help="START:END s from the first sample",
    )
    p.add_argument(
        "--trim-cycles",
        type=int,
        default=0,
        help="leave out N cycles at the start and end of each walk",
    )
    p.add_argument(
        "--keep-turns",
        action="store_true",
        help="count the cycles that overlap a turn (by default rejected, reason 'turn')",
    )
    p.add_argument("--progress", action="store_true", help="print stage messages on stderr")
    p.add_argument("--timings", action="store_true", help="print stage timings as JSON")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("simulate", help="write a simulated recording (with ground truth)")
    p.add_argument("--out", required=True, help="recording CSV to write")
    p.add_argument("--truth", default=None, help="folder for the true angles and events")
    p.add_argument(
        "--imu",
        action="store_true",
        help="also write every sensor's gyroscope (rad/s) and accelerometer (m/s²) columns",
    )
    _add_simulation_options(p, 60.0)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("demo", help="simulate a walk, analyse it, show where the results are")
    p.add_argument("--out", default="demo-output")
    _add_simulation_options(p, 60.0)
    p.set_defaults(func=cmd_demo)

    for module in _COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{module}").register(sub)
    return parser


#: error bases of the other layers, checked only when their module is loaded (importing them
#: up front would add ~0.6 s to every command's start-up)
_USER_ERRORS = (
    ("gaitdash.devices.base", "DeviceError"),
    ("gaitdash.services.errors", "ServiceError"),
    ("gaitdash.errors", "NotFound"),
    ("gaitdash.errors", "Conflict"),
    ("gaitdash.storage.errors", "StorageError"),
)


def _is_user_error(exc: Exception) -> bool:
    for module, name in _USER_ERRORS:
        mod = sys.modules.get(module)
        if mod is not None and isinstance(exc, getattr(mod, name)):
            return True
    return False


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (CoreError, UsageError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        print(f"error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the contract: one line, never a traceback
        if _is_user_error(exc):
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if os.environ.get("GAITDASH_DEBUG"):
            raise
        print(
            f"error: internal error ({type(exc).__name__}: {exc}); "
            "set GAITDASH_DEBUG=1 for details",
            file=sys.stderr,
        )
        return 1
