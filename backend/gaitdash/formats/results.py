"""Result files of an analysis (the ``analyze`` contract) and of a simulation's truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..core.catalogue import SPATIOTEMPORAL_PARAMETERS, TABLE6_PARAMETERS
from ..core.cycles import mean_sd
from .table import write_table


def write_analysis(analysis, out_dir: Path) -> dict[str, Path]:
    """Write angles, events, cycles, parameters and summary files of an analysis into a folder."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {}
    files["angles"] = out_dir / "angles.csv"
    write_table(
        files["angles"],
        {"time": analysis.time_s, **analysis.angles},
        decimals={"time": 6, **{k: 4 for k in analysis.angles}},
    )

    sides, names, times = [], [], []
    for side, r in analysis.sides.items():
        for name, t in (("heel_strike", r.events.heel_strike_s), ("toe_off", r.events.toe_off_s)):
            sides += [side] * t.size
            names += [name] * t.size
            times.append(t)
    t_all = np.concatenate(times) if times else np.empty(0)
    order = np.argsort(t_all, kind="stable")
    files["events"] = out_dir / "events.csv"
    write_table(
        files["events"],
        {
            "side": np.array(sides, dtype=object)[order],
            "event": np.array(names, dtype=object)[order],
            "time": t_all[order],
        },
        decimals=6,
    )

    c_side, c_angle, c_pct, c_mean, c_sd = [], [], [], [], []
    pct = np.arange(101, dtype=float)
    for side, r in analysis.sides.items():
        for col, curves in r.curves.items():
            m, s = mean_sd(curves)
            c_side += [side] * 101
            c_angle += [col[len(side) + 1 :]] * 101
            c_pct.append(pct)
            c_mean.append(m)
            c_sd.append(s)

    def cat(xs: list[np.ndarray]) -> np.ndarray:
        return np.concatenate(xs) if xs else np.empty(0)

    files["cycles"] = out_dir / "cycles.csv"
    write_table(
        files["cycles"],
        {
            "side": np.array(c_side, dtype=object),
            "angle": np.array(c_angle, dtype=object),
            "percent": cat(c_pct),
            "mean": cat(c_mean),
            "sd": cat(c_sd),
        },
        decimals={"percent": 0, "mean": 4, "sd": 4},
    )

    # parameters.csv: one row per accepted cycle; the contract's columns first, then extras.
    # Names and decimals of the parameters are the catalogue's (csv_column, csv_decimals).
    st = {p.id: p for p in SPATIOTEMPORAL_PARAMETERS}
    lead = [st["stride_time_s"], st["stance_percent"], *TABLE6_PARAMETERS]
    tail = [st["swing_percent"], st["step_time_s"]]
    per_cycle = lead + tail
    time_cols = ("start", "end", "toe_off")
    names = ["side", "cycle", "start", "end", *(str(p.csv_column) for p in lead), "toe_off"]
    names += [str(p.csv_column) for p in tail]
    cols: dict[str, list] = {k: [] for k in names}
    for side, r in analysis.sides.items():
        acc = r.cycles.accepted
        cols["side"] += [side] * int(acc.sum())
        cols["cycle"].append(np.flatnonzero(acc) + 1)
        cols["start"].append(r.cycles.start_s[acc])
        cols["end"].append(r.cycles.end_s[acc])
        cols["toe_off"].append(r.cycles.toe_off_s[acc])
        for p in per_cycle:
            cols[str(p.csv_column)].append(r.per_cycle(p.id))
    table = {k: (np.array(v, dtype=object) if k == "side" else cat(v)) for k, v in cols.items()}
    files["parameters"] = out_dir / "parameters.csv"
    write_table(
        files["parameters"],
        table,
        decimals={
            "cycle": 0,
            **dict.fromkeys(time_cols, 6),
            **{str(p.csv_column): p.csv_decimals for p in per_cycle},
        },
    )

    files["turns"] = write_turns(analysis.turns, out_dir / "turns.csv")

    files["summary"] = out_dir / "summary.json"
    files["summary"].write_text(json.dumps(analysis.summary().to_dict(), indent=2) + "\n")
    return files


def write_turns(turns, path: Path) -> Path:
    """``turns.csv``: one row per turn, ``start_s``, ``end_s``, ``angle_deg`` (left positive)."""
    write_table(
        path,
        {
            "start_s": np.array([x.start_s for x in turns], dtype=float),
            "end_s": np.array([x.end_s for x in turns], dtype=float),
            "angle_deg": np.array([x.angle_deg for x in turns], dtype=float),
        },
        decimals={"start_s": 6, "end_s": 6, "angle_deg": 2},
    )
    return path


def write_truth(walk, out_dir: Path) -> None:
    """Ground truth of a simulation: true angles and events in the analyze output format."""
    out_dir.mkdir(parents=True, exist_ok=True)
    write_table(out_dir / "angles.csv", {"time": walk.time_s, **walk.angles}, decimals=6)
    rows = sorted(
        (t, side, name) for side, ev in walk.events.items() for name, ts in ev.items() for t in ts
    )
    write_table(
        out_dir / "events.csv",
        {
            "side": np.array([r[1] for r in rows], dtype=object),
            "event": np.array([r[2] for r in rows], dtype=object),
            "time": np.array([r[0] for r in rows], dtype=float),
        },
        decimals=6,
    )
