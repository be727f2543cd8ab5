"""The ``gaitdash`` command: thin wrappers over the core.

Every failure the user can cause ends in one line ``error: ...`` on standard error and a
non-zero exit status, never a traceback (set ``GAITDASH_DEBUG=1`` to see one).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .core.errors import CoreError

EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """Bad command-line values."""


class Progress:
    """Stage messages on standard error, when it is a terminal or ``--progress`` is given."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        if self.enabled:
            print(f"[{time.perf_counter() - self.t0:6.2f} s] {message}", file=sys.stderr, flush=True)


def _window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise UsageError(f"--calibration must look like START:END in seconds, got '{text}'") from None
    if not (np.isfinite(a) and np.isfinite(b)) or b <= a or a < 0:
        raise UsageError(f"--calibration END must be after START (both >= 0 s), got '{text}'")
    return a, b


# --- analyze --------------------------------------------------------------------------------
def write_analysis(analysis, out_dir: Path) -> dict[str, Path]:
    """Write angles, events, cycles, parameters and summary files of an analysis into a folder."""
    from .core.cycles import mean_sd
    from .core.parameters import TABLE6
    from .formats.recording_csv import write_table

    out_dir.mkdir(parents=True, exist_ok=True)
    files = {}
    files["angles"] = out_dir / "angles.csv"
    write_table(files["angles"], {"time": analysis.time_s, **analysis.angles},
                decimals={"time": 6, **{k: 4 for k in analysis.angles}})

    sides, names, times = [], [], []
    for side, r in analysis.sides.items():
        for name, t in (("heel_strike", r.events.heel_strike_s), ("toe_off", r.events.toe_off_s)):
            sides += [side] * t.size
            names += [name] * t.size
            times.append(t)
    t_all = np.concatenate(times) if times else np.empty(0)
    order = np.argsort(t_all, kind="stable")
    files["events"] = out_dir / "events.csv"
    write_table(files["events"], {"side": np.array(sides, dtype=object)[order],
                                  "event": np.array(names, dtype=object)[order],
                                  "time": t_all[order]}, decimals=6)

    c_side, c_angle, c_pct, c_mean, c_sd = [], [], [], [], []
    pct = np.arange(101, dtype=float)
    for side, r in analysis.sides.items():
        for col, curves in r.curves.items():
            m, s = mean_sd(curves)
            c_side += [side] * 101
            c_angle += [col[len(side) + 1:]] * 101
            c_pct.append(pct)
            c_mean.append(m)
            c_sd.append(s)
    cat = lambda xs: np.concatenate(xs) if xs else np.empty(0)
    files["cycles"] = out_dir / "cycles.csv"
    write_table(files["cycles"], {"side": np.array(c_side, dtype=object),
                                  "angle": np.array(c_angle, dtype=object),
                                  "percent": cat(c_pct), "mean": cat(c_mean), "sd": cat(c_sd)},
                decimals={"percent": 0, "mean": 4, "sd": 4})

    cols: dict[str, list] = {k: [] for k in ("side", "cycle", "start", "end", "stride_time",
                                            "stance_percent", *TABLE6, "toe_off", "swing_percent",
                                            "step_time")}
    for side, r in analysis.sides.items():
        acc = r.cycles.accepted
        n = int(acc.sum())
        cols["side"] += [side] * n
        cols["cycle"].append(np.flatnonzero(acc) + 1)
        cols["start"].append(r.cycles.start_s[acc])
        cols["end"].append(r.cycles.end_s[acc])
        cols["toe_off"].append(r.cycles.toe_off_s[acc])
        for k in ("stride_time", "stance_percent", "swing_percent"):
            cols[k].append(r.spatiotemporal[k])
        for k in TABLE6:
            cols[k].append(r.table6.get(k, np.full(n, np.nan)))
        cols["step_time"].append(r.step_time_s if r.step_time_s.size else np.full(n, np.nan))
    table = {k: (np.array(v, dtype=object) if k == "side" else cat(v)) for k, v in cols.items()}
    files["parameters"] = out_dir / "parameters.csv"
    write_table(files["parameters"], table,
                decimals={"cycle": 0, "start": 6, "end": 6, "toe_off": 6, "stride_time": 4,
                          "step_time": 4, **{k: 3 for k in ("stance_percent", "swing_percent", *TABLE6)}})

    files["summary"] = out_dir / "summary.json"
    files["summary"].write_text(json.dumps(analysis.summary(), indent=2) + "\n")
    return files


def cmd_analyze(args) -> int:
    from .core.analysis import AnalysisSettings, analyze
    from .core.cycles import CycleSettings
    from .formats.recording_csv import read_recording

    progress = Progress(args.progress or sys.stderr.isatty())
    window = _window(args.calibration)
    tic = time.perf_counter()
    rec = read_recording(args.recording)
    t_parse = time.perf_counter() - tic
    progress(f"read {rec.n_samples} samples of {len(rec.sensors)} sensors "
             f"({rec.duration_s:.1f} s at {rec.sample_rate_hz:.0f} Hz)")
    settings = AnalysisSettings(calibration_window_s=window,
                                cycles=CycleSettings(trim_cycles=args.trim_cycles))
    result = analyze(rec, settings)
    progress("calibrated, angles, events and cycles computed")
    tic = time.perf_counter()
    out = Path(args.out)
    write_analysis(result, out)
    t_write = time.perf_counter() - tic
    progress(f"wrote results to {out}")
    if args.timings:
        timings = {"parse": t_parse, **result.timings_s, "write": t_write}
        print(json.dumps({k: round(v, 4) for k, v in timings.items()}))
    else:
        summary = result.summary()
        parts = [f"{s}: {d['cycles']} cycles ({d['rejected_cycles']} rejected), "
                 f"cadence {d['cadence_steps_per_min'] or float('nan'):.1f} steps/min"
                 for s, d in summary["sides"].items()]
        print(f"analysed {args.recording}: " + "; ".join(parts))
        print(f"results in {out.resolve()}")
    return 0


# --- simulate -------------------------------------------------------------------------------
def _simulation_settings(args):
    from .core.simulate import SimulationSettings

    sides = {"both": ("right", "left"), "right": ("right",), "left": ("left",)}[args.sides]
    if args.duration_s <= args.standing_s:
        raise UsageError("--duration-s must be longer than the standing calibration (--standing-s)")
    return SimulationSettings(
        duration_s=args.duration_s, sample_rate_hz=args.sample_rate_hz, standing_s=args.standing_s,
        preset=args.preset, stride_time_s=args.stride_time_s, stride_time_cv=args.stride_time_cv,
        sides=sides, mountings=args.mountings, noise_deg=args.noise_deg,
        heading_drift_deg_per_min=args.drift_deg_per_min, sign_flips=not args.no_sign_flips,
        seed=args.seed,
    )


def write_truth(walk, out_dir: Path) -> None:
    """Ground truth of a simulation: true angles and events in the analyze output format."""
    from .formats.recording_csv import write_table

    out_dir.mkdir(parents=True, exist_ok=True)
    write_table(out_dir / "angles.csv", {"time": walk.time_s, **walk.angles}, decimals=6)
    rows = sorted((t, side, name) for side, ev in walk.events.items() for name, ts in ev.items()
                  for t in ts)
    write_table(out_dir / "events.csv", {
        "side": np.array([r[1] for r in rows], dtype=object),
        "event": np.array([r[2] for r in rows], dtype=object),
        "time": np.array([r[0] for r in rows], dtype=float)}, decimals=6)


def cmd_simulate(args) -> int:
    from .core.simulate import simulate_walk
    from .formats.recording_csv import write_recording

    cfg = _simulation_settings(args)
    walk = simulate_walk(cfg)
    comments = {"source": "gaitdash simulate", "preset": cfg.preset, "seed": str(cfg.seed),
                "calibration_window_s": f"0:{cfg.standing_s:g}"}
    write_recording(args.out, walk.recording(), comments=comments)
    if args.truth:
        write_truth(walk, Path(args.truth))
    print(f"wrote {walk.time_s.size} samples of {len(walk.quaternions)} sensors "
          f"({cfg.duration_s:g} s at {cfg.sample_rate_hz:g} Hz, preset {cfg.preset}) to {args.out}")
    return 0


def cmd_demo(args) -> int:
    """Simulate a patient walking, analyse it, and say where the results are."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rec = out / "recording.csv"
    sim_args = argparse.Namespace(**{**vars(args), "out": str(rec), "truth": str(out / "truth")})
    cmd_simulate(sim_args)
    ana_args = argparse.Namespace(recording=str(rec), out=str(out / "analysis"),
                                  calibration=f"0:{args.standing_s:g}", trim_cycles=0,
                                  progress=False, timings=False)
    cmd_analyze(ana_args)
    print(f"open {out.resolve() / 'analysis' / 'summary.json'} for the parameters, "
          f"cycles.csv for the mean ± SD curves; the simulator's truth is in {out.resolve() / 'truth'}")
    return 0


# --- parser ---------------------------------------------------------------------------------
def _add_simulation_options(p: argparse.ArgumentParser, duration: float) -> None:
    from .core.simulate import PRESETS

    p.add_argument("--duration-s", type=float, default=duration, help="length of the recording")
    p.add_argument("--sample-rate-hz", type=float, default=100.0)
    p.add_argument("--standing-s", type=float, default=5.0, help="standing calibration at the start")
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
    p.add_argument("--calibration", default="0:5", help="START:END s from the first sample")
    p.add_argument("--trim-cycles", type=int, default=0,
                   help="leave out N cycles at the start and end of each walk")
    p.add_argument("--progress", action="store_true", help="print stage messages on stderr")
    p.add_argument("--timings", action="store_true", help="print stage timings as JSON")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("simulate", help="write a simulated recording (with ground truth)")
    p.add_argument("--out", required=True, help="recording CSV to write")
    p.add_argument("--truth", default=None, help="folder for the true angles and events")
    _add_simulation_options(p, 60.0)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("demo", help="simulate a walk, analyse it, show where the results are")
    p.add_argument("--out", default="demo-output")
    _add_simulation_options(p, 60.0)
    p.set_defaults(func=cmd_demo)
    return parser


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
    except Exception as exc:
        if os.environ.get("GAITDASH_DEBUG"):
            raise
        print(f"error: internal error ({type(exc).__name__}: {exc}); "
              "set GAITDASH_DEBUG=1 for details", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
