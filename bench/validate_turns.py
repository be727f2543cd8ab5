"""Turns from a lower-back IMU against optical (stereophotogrammetric) reference turns (mobgap).

Data: ``../shared/data/mobgap_example`` (Mobilise-D lab example: lower-back IMU, 100 Hz,
acc in g, gyro in deg/s, no orientation). Test11 (~137-227 s of simulated daily living) of
each participant (HA/001, HA/002, MS/001) is run through
:func:`gaitdash.core.turns.detect_turns`; the heading rate is the gyro projected on the
direction of gravity (:func:`gaitdash.core.turns.vertical_rate_dps` with ``acc``).

Reference: the ``Stereophoto`` continuous walking periods and their ``Turn_Start``,
``Turn_End`` and ``Turn_Angle`` (left positive, as ours). The INDIP reference of the same
files is not used: its turn angles often have the opposite sign of both the optical
reference and the gyroscope (e.g. HA/002 62-65 s: INDIP -147 deg, gyro +133 deg), and its
boundaries disagree with the optical ones by seconds.

Figures:

The optical reference sees only its capture volume, so its turns start or end with its
walking periods; detections are clipped to the walking period they overlap most.

- found: reference turns of at least ``BIG_DEG`` overlapped by a detected turn of the same
  sign; their start / end errors (detection minus reference, s): median and maximum of the
  absolute value, and how many have both within ``TOLERANCE_S``;
- false turns: detections overlapping a reference walking period that overlap no optical
  reference turn of the same sign (of any angle) and no INDIP turn (of either sign), per
  2 minutes of reference walking.

Where the optical boundaries and the gyroscope disagree by more than ``TOLERANCE_S`` the
gyroscope's heading shows the turn going on (e.g. HA/001 41.7-45.4 s: +172 deg, the optical
turn 42.78-44.52 s +112 deg; MS/001 124.2-129.8 s: -208 deg, optical 125.21-127.18 s -144
deg, INDIP 124.06-129.84 s -181 deg): the optical reference has a part of the turn.

Where the boundaries disagree, the listing gives the evidence from the sensor itself: the
filtered heading rate at the reference's start and end (a turn still going on shows tens of
deg/s there) and the heading change the gyroscope measures between the reference's
boundaries, next to the reference's angle.

Simulated truth (printed first): the forward-kinematic walk of
:func:`gaitdash.lab.simulate.simulate_walk` with six whole-body turns of 60-180 deg over
1.0-3.0 s (smoothstep heading, the turn's start and end known exactly), realistic IMU
noise, through the pelvis sensor's gyroscope and orientation as the server analyses a
trial. The same figures: found, start / end errors, both within ``TOLERANCE_S``, false
turns per 2 minutes of walking.

    .venv/bin/python bench/validate_turns.py [--data DIR] [--seeds N]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "backend"))

DATA = ROOT.parent / "shared" / "data" / "mobgap_example"
PARTICIPANTS = ("HA/001", "HA/002", "MS/001")
TEST = ("Test11", "Trial1")
REFERENCE = "Stereophoto"
OTHER = "INDIP"
#: reference turns this large must be found
BIG_DEG = 90.0
#: a detected turn's start and end must be within this of the reference's
TOLERANCE_S = 0.5


@dataclass(frozen=True)
class RefTurn:
    start_s: float
    end_s: float
    angle_deg: float


@dataclass(frozen=True)
class Trial:
    """One participant's trial: the sensor signals and the reference."""

    name: str
    time_s: np.ndarray
    gyro_dps: np.ndarray
    acc_g: np.ndarray
    walks: list[tuple[float, float]]
    turns: list[RefTurn]
    other_turns: list[RefTurn]  #: the INDIP reference's (signs unreliable)


@dataclass(frozen=True)
class Score:
    name: str
    n_big: int
    n_found: int
    start_err_s: np.ndarray
    end_err_s: np.ndarray
    n_detected: int
    n_false: int
    walking_s: float
    false_turns: list  # the detections counted as false


def load_trial(data: Path, participant: str) -> Trial:
    from scipy.io import loadmat

    d = loadmat(data / "lab" / participant / "data.mat", simplify_cells=True)["data"]
    tr = d["TimeMeasure1"][TEST[0]][TEST[1]]
    su = tr["SU"]["LowerBack"]
    gyro = np.asarray(su["Gyr"], float)
    rate = float(np.atleast_1d(su["Fs"]["Gyr"] if isinstance(su["Fs"], dict) else su["Fs"])[0])
    t = np.arange(gyro.shape[0]) / rate
    walks, turns = _reference(tr, REFERENCE)
    other = _reference(tr, OTHER)[1] if OTHER in tr["Standards"] else []
    return Trial(participant, t, gyro, np.asarray(su["Acc"], float), walks, turns, other)


def _reference(tr, system: str) -> tuple[list[tuple[float, float]], list[RefTurn]]:
    periods = tr["Standards"][system]["ContinuousWalkingPeriod"]
    if isinstance(periods, dict):
        periods = [periods]
    walks, turns = [], []
    for wb in periods:
        walks.append((float(wb["Start"]), float(wb["End"])))
        for a, b, ang in zip(
            np.atleast_1d(wb["Turn_Start"]),
            np.atleast_1d(wb["Turn_End"]),
            np.atleast_1d(wb["Turn_Angle"]),
            strict=True,
        ):
            turns.append(RefTurn(float(a), float(b), float(ang)))
    return walks, turns


def detect(trial: Trial, settings=None):
    from gaitdash.core.turns import detect_turns, vertical_rate_dps

    rate = vertical_rate_dps(trial.time_s, np.radians(trial.gyro_dps), acc=trial.acc_g)
    return detect_turns(rate, trial.time_s, settings)


def clipped(trial: Trial, detected) -> list:
    """Detections clipped to the reference walking period they overlap most (the optical
    reference sees only its capture volume: its turns start and end with its walks)."""
    from gaitdash.core.turns import Turn

    out = []
    for d in detected:
        overlap = [(min(d.end_s, b) - max(d.start_s, a), a, b) for a, b in trial.walks]
        best = max(overlap, default=(0.0, 0.0, 0.0))
        if best[0] > 0:
            out.append(Turn(max(d.start_s, best[1]), min(d.end_s, best[2]), d.angle_deg))
    return out


def score(trial: Trial, detected) -> Score:
    detected = clipped(trial, detected)
    big = [r for r in trial.turns if abs(r.angle_deg) >= BIG_DEG]
    start_err, end_err = [], []
    for r in big:
        same = [
            d
            for d in detected
            if np.sign(d.angle_deg) == np.sign(r.angle_deg)
            and d.start_s < r.end_s
            and d.end_s > r.start_s
        ]
        if not same:
            continue
        best = min(same, key=lambda d: abs(d.start_s - r.start_s) + abs(d.end_s - r.end_s))
        start_err.append(best.start_s - r.start_s)
        end_err.append(best.end_s - r.end_s)

    def explained(d) -> bool:
        return any(
            d.start_s < r.end_s
            and d.end_s > r.start_s
            and np.sign(d.angle_deg) == np.sign(r.angle_deg)
            for r in trial.turns
        ) or any(d.start_s < r.end_s and d.end_s > r.start_s for r in trial.other_turns)

    false = [d for d in detected if not explained(d)]
    return Score(
        trial.name,
        len(big),
        len(start_err),
        np.array(start_err),
        np.array(end_err),
        len(detected),
        len(false),
        float(sum(b - a for a, b in trial.walks)),
        false,
    )


def validate_trials(data: Path = DATA, settings=None) -> list[tuple[Trial, list, Score]]:
    """Each participant's trial, its detected turns and their score (each file read once)."""
    out = []
    for p in PARTICIPANTS:
        trial = load_trial(data, p)
        detected = detect(trial, settings)
        out.append((trial, detected, score(trial, detected)))
    return out


def validate(data: Path = DATA, settings=None) -> list[Score]:
    return [s for _, _, s in validate_trials(data, settings)]


def totals(scores: list[Score]) -> dict[str, float]:
    """Pooled figures: share found, worst |start|/|end| error, false turns per 2 min."""
    n_big = sum(s.n_big for s in scores)
    found = sum(s.n_found for s in scores)
    errs_s = np.concatenate([s.start_err_s for s in scores] + [np.empty(0)])
    errs_e = np.concatenate([s.end_err_s for s in scores] + [np.empty(0)])
    walking = sum(s.walking_s for s in scores)
    false = sum(s.n_false for s in scores)
    within = int(np.sum((np.abs(errs_s) <= TOLERANCE_S) & (np.abs(errs_e) <= TOLERANCE_S)))
    return {
        "reference_turns": n_big,
        "found": found,
        "within_tolerance": within,
        "within_tolerance_percent": 100.0 * within / n_big if n_big else float("nan"),
        "median_abs_start_err_s": float(np.median(np.abs(errs_s))) if errs_s.size else 0.0,
        "median_abs_end_err_s": float(np.median(np.abs(errs_e))) if errs_e.size else 0.0,
        "found_percent": 100.0 * found / n_big if n_big else float("nan"),
        "max_abs_start_err_s": float(np.max(np.abs(errs_s), initial=0.0)),
        "max_abs_end_err_s": float(np.max(np.abs(errs_e), initial=0.0)),
        "false_turns": false,
        "walking_s": walking,
        "false_per_2_min": false / (walking / 120.0) if walking else float("nan"),
    }


#: whole-body turns of the simulated walk: (start_s, angle_deg, duration_s)
SIMULATED_TURNS = (
    (15.0, 90.0, 1.5),
    (30.0, -180.0, 2.5),
    (45.0, 135.0, 2.0),
    (60.0, -60.0, 1.2),
    (75.0, 180.0, 3.0),
    (90.0, -90.0, 1.0),
)
SIMULATED_S = 105.0


@dataclass(frozen=True)
class SimulatedScore:
    """Per true turn (in ``SIMULATED_TURNS`` order, seed after seed): start / end errors
    (detection minus truth, s; NaN when not found), angle errors (deg); false turns and the
    seconds of walking they were looked for in."""

    start_err_s: np.ndarray
    end_err_s: np.ndarray
    angle_err_deg: np.ndarray
    n_false: int
    walking_s: float


def simulated(
    seeds: int = 3, settings=None, feet_only: bool = False, preset: str = "normal"
) -> SimulatedScore:
    """Turns of simulated walks with realistic IMU noise against their exact truth: from the
    pelvis sensor, or with ``feet_only`` from the feet's heading (no pelvis sensor worn)."""
    from gaitdash.core.recording import Recording
    from gaitdash.core.turns import Turn, recording_turns, turns_overlap
    from gaitdash.lab.simulate import REALISTIC_IMU_NOISE, SimulationSettings, simulate_walk

    truth = [Turn(t0, t0 + dur, ang) for t0, ang, dur in SIMULATED_TURNS]

    start, end, angle = [], [], []
    n_false, walking = 0, 0.0
    for seed in range(seeds):
        sim = SimulationSettings(
            duration_s=SIMULATED_S,
            turns=SIMULATED_TURNS,
            seed=seed,
            preset=preset,
            **REALISTIC_IMU_NOISE,
        )
        rec = simulate_walk(sim).recording()
        if feet_only:
            feet = [k for k in rec.quaternions if k.endswith("_foot")]
            rec = Recording(
                rec.time_s,
                {k: rec.quaternions[k] for k in feet},
                metadata=rec.metadata,
                gyro={k: rec.gyro[k] for k in feet},
                acc={k: rec.acc[k] for k in feet},
            )
        found = recording_turns(rec, settings)
        a = np.array([d.start_s for d in found])
        b = np.array([d.end_s for d in found])
        for r in truth:
            same = [
                d
                for d, hit in zip(found, turns_overlap([r], a, b), strict=True)
                if hit and np.sign(d.angle_deg) == np.sign(r.angle_deg)
            ]
            if not same:
                start.append(np.nan), end.append(np.nan), angle.append(np.nan)
                continue
            d = same[0]
            start.append(d.start_s - r.start_s)
            end.append(d.end_s - r.end_s)
            angle.append(d.angle_deg - r.angle_deg)
        n_false += int(np.sum(~turns_overlap(truth, a, b)))
        walking += SIMULATED_S - sim.standing_s
    return SimulatedScore(np.array(start), np.array(end), np.array(angle), n_false, walking)


def simulated_totals(score: SimulatedScore) -> dict[str, float]:
    """Share found, median / max |start| and |end| error, both within tolerance, false / 2 min."""
    ok = np.isfinite(score.start_err_s)
    s, e = np.abs(score.start_err_s[ok]), np.abs(score.end_err_s[ok])
    n = score.start_err_s.size
    return {
        "turns": n,
        "found": int(ok.sum()),
        "found_percent": 100.0 * ok.sum() / n,
        "median_abs_start_err_s": float(np.median(s)),
        "median_abs_end_err_s": float(np.median(e)),
        "max_abs_start_err_s": float(np.max(s, initial=0.0)),
        "max_abs_end_err_s": float(np.max(e, initial=0.0)),
        "within_tolerance": int(np.sum((s <= TOLERANCE_S) & (e <= TOLERANCE_S))),
        "median_abs_angle_err_deg": float(np.median(np.abs(score.angle_err_deg[ok]))),
        "false_turns": score.n_false,
        "false_per_2_min": score.n_false / (score.walking_s / 120.0),
    }


def disagreements(trial: Trial, detected) -> list[str]:
    """For each big reference turn whose boundaries are not both within ``TOLERANCE_S`` of a
    detection: the filtered heading rate at the reference's start and end, and the heading
    change the gyroscope measures between them."""
    from gaitdash.core.events import lowpass
    from gaitdash.core.turns import TurnSettings, vertical_rate_dps

    t = trial.time_s
    rate = vertical_rate_dps(t, np.radians(trial.gyro_dps), acc=trial.acc_g)
    w = lowpass(rate, 1.0 / float(np.median(np.diff(t))), TurnSettings().lowpass_hz)
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    lines = []
    for r in trial.turns:
        if abs(r.angle_deg) < BIG_DEG:
            continue
        same = [
            d
            for d in clipped(trial, detected)
            if np.sign(d.angle_deg) == np.sign(r.angle_deg)
            and abs(d.start_s - r.start_s) <= TOLERANCE_S
            and abs(d.end_s - r.end_s) <= TOLERANCE_S
        ]
        if same:
            continue
        i0, i1 = np.searchsorted(t, [r.start_s, r.end_s]).clip(0, t.size - 1)
        lines.append(
            f"{r.start_s:.2f}-{r.end_s:.2f} s {r.angle_deg:+.0f} deg: heading rate "
            f"{w[i0]:+.0f} deg/s at its start, {w[i1]:+.0f} deg/s at its end; the gyroscope "
            f"turns {heading[i1] - heading[i0]:+.0f} deg between them"
        )
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--seeds", type=int, default=3, help="simulated walks (default 3)")
    args = ap.parse_args()
    _print_simulated(args.seeds)
    if not args.data.is_dir():
        print(f"no data at {args.data}", file=sys.stderr)
        return 1
    results = validate_trials(args.data)
    print(
        f"reference: {REFERENCE} turns >= {BIG_DEG:g} deg; found = overlapped by a detection "
        "of the same sign; errors = detection - reference (s)"
    )
    print(
        f"{'trial':8s} {'ref':>4s} {'found':>5s} {'start err s (med, max|.|)':>26s} "
        f"{'end err s (med, max|.|)':>24s} {'det.':>4s} {'false':>5s} {'walking s':>9s}"
    )
    for trial, detected, s in results:

        def fmt(e):
            return f"{np.median(e):+.2f}, {np.max(np.abs(e)):.2f}" if e.size else "-"

        print(
            f"{s.name:8s} {s.n_big:4d} {s.n_found:5d} {fmt(s.start_err_s):>26s} "
            f"{fmt(s.end_err_s):>24s} {s.n_detected:4d} {s.n_false:5d} {s.walking_s:9.1f}"
        )
        for d in s.false_turns:
            print(f"{'':8s} false: {d.start_s:.2f}-{d.end_s:.2f} s, {d.angle_deg:+.0f} deg")
        for line in disagreements(trial, detected):
            print(f"{'':8s} outside {TOLERANCE_S:g} s: {line}")
    tot = totals([s for _, _, s in results])
    print(
        f"all: {tot['found']}/{tot['reference_turns']} reference turns found "
        f"({tot['found_percent']:.0f} %); median |error| start "
        f"{tot['median_abs_start_err_s']:.2f} s, end {tot['median_abs_end_err_s']:.2f} s "
        f"(max {tot['max_abs_start_err_s']:.2f} s, {tot['max_abs_end_err_s']:.2f} s); "
        f"start and end both within {TOLERANCE_S:g} s: {tot['within_tolerance']}/"
        f"{tot['reference_turns']} ({tot['within_tolerance_percent']:.0f} %)"
    )
    print(
        f"false turns: {tot['false_turns']} in {tot['walking_s']:.0f} s of reference walking "
        f"({tot['false_per_2_min']:.2f} per 2 min)"
    )
    return 0


def _print_simulated(seeds: int) -> None:
    print(
        f"simulated truth: {seeds} walks of {SIMULATED_S:g} s per row, {len(SIMULATED_TURNS)} "
        "turns each (60-180 deg over 1.0-3.0 s), realistic IMU noise"
    )
    rows = [("pelvis gyroscope, normal", False, "normal")] + [
        (f"feet only, {p}", True, p) for p in ("normal", "stiff_knee", "crouch")
    ]
    for label, feet_only, preset in rows:
        tot = simulated_totals(simulated(seeds, feet_only=feet_only, preset=preset))
        _print_simulated_row(label, tot)
    print()


def _print_simulated_row(label: str, tot: dict) -> None:
    print(
        f"  {label}: {tot['found']}/{tot['turns']} found; median |error| start "
        f"{tot['median_abs_start_err_s']:.2f} s, end {tot['median_abs_end_err_s']:.2f} s "
        f"(max {tot['max_abs_start_err_s']:.2f} s, {tot['max_abs_end_err_s']:.2f} s); both "
        f"within {TOLERANCE_S:g} s: {tot['within_tolerance']}/{tot['turns']}; angle "
        f"median |error| {tot['median_abs_angle_err_deg']:.1f} deg; false turns "
        f"{tot['false_turns']} ({tot['false_per_2_min']:.2f} per 2 min)"
    )


if __name__ == "__main__":
    sys.exit(main())
