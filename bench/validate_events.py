"""Heel strike and toe off of foot-worn gyroscopes against optical motion capture (gaitmap).

Data: ``../shared/data/gaitmap_example`` (both feet, 204.8 Hz, gyro in deg/s; 57 strides
with motion-capture initial contact ``ic`` / toe off ``tc`` as sample indices; ``pre_ic`` is
the initial contact that starts a stride, ``ic`` the one that ends it). Both the pre-rotated
``imu_sample.csv`` and the original sensor frames ``imu_sample_not_rotated.csv`` are run
through :func:`gaitdash.core.foot.detect_foot_events` with the sagittal axis *estimated*
(no calibration, no knowledge of the mounting).

Per file and foot, for heel strike (HS) and toe off (TO): reference events, matched ones
(a detection within ``TOLERANCE_S``), false detections (further than that from every
reference event of the kind, inside the reference's time span), median and 95th
percentile of the absolute error and the bias (mean signed error, detection minus
reference), in ms; and strides found (its ``pre_ic``, ``tc`` and ``ic`` all matched).

The reference misses a few real events: the left foot's stride 13 (from 16.2 s, 2.3 s long
where the others last 1.1 s) is a turn in which that foot steps twice. The motion-capture
heel marker shows it landing at ~17.3 s and at rest on the floor until ~17.6 s (the script
prints the marker's rest intervals inside such strides), but the event list has no contact
in between. Detections strictly inside a reference stride longer than ``IRREGULAR`` times
the foot's median stride are therefore counted apart ("irr."), not as false.

    .venv/bin/python bench/validate_events.py [--data DIR]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "backend"))

DATA = ROOT.parent / "shared" / "data" / "gaitmap_example"
FILES = ("imu_sample.csv", "imu_sample_not_rotated.csv")
RATE_HZ = 204.8
MOCAP_HZ = 100.0
#: a detection further than this from a reference event does not match it
TOLERANCE_S = 0.08
#: a reference stride this many times longer than the foot's median one is irregular
IRREGULAR = 1.5
#: motion-capture marker at rest: slower than this (m/s) for at least REST_MIN_S
REST_SPEED_M_S = 0.1
REST_MIN_S = 0.2


def load_imu(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Time (s) and per foot ('left', 'right') the gyroscope (n, 3) in rad/s."""
    import pandas as pd

    frame = pd.read_csv(path, header=[0, 1], index_col=0)
    gyro = {
        side: np.radians(
            np.column_stack([frame[(f"{side}_sensor", f"gyr_{a}")].to_numpy(float) for a in "xyz"])
        )
        for side in ("left", "right")
    }
    return np.arange(len(frame)) / RATE_HZ, gyro


@dataclass
class Reference:
    """Motion-capture events of one foot, seconds."""

    heel_strike: np.ndarray  #: every initial contact (pre_ic and ic)
    toe_off: np.ndarray
    strides: np.ndarray  #: (k, 3): pre_ic, tc, ic


def load_reference(data: Path) -> dict[str, Reference]:
    import pandas as pd

    ref = pd.read_csv(data / "stride_events_sample.csv")
    out = {}
    for side in ("left", "right"):
        r = ref[ref["foot"] == side]
        strides = r[["pre_ic", "tc", "ic"]].to_numpy(float) / RATE_HZ
        out[side] = Reference(np.unique(strides[:, [0, 2]]), np.sort(strides[:, 1]), strides)
    return out


def load_rest(data: Path) -> dict[str, dict[str, np.ndarray]]:
    """Per foot, the (k, 2) [start, end] times (s) the heel ('FCC') and toe marker rest."""
    import pandas as pd

    m = pd.read_csv(data / "mocap_sample.csv", header=[0, 1], index_col=0)
    out: dict[str, dict[str, np.ndarray]] = {}
    for side, p in (("left", "L"), ("right", "R")):
        out[side] = {}
        for marker in ("FCC", "TOE"):
            xyz = np.column_stack([m[(f"{p}_{marker}", a)].to_numpy(float) for a in "xyz"]) / 1000
            speed = np.linalg.norm(np.gradient(xyz, axis=0), axis=1) * MOCAP_HZ
            rest = np.concatenate([[False], speed < REST_SPEED_M_S, [False]])
            edges = np.flatnonzero(np.diff(rest.astype(int)))
            runs = edges.reshape(-1, 2) / MOCAP_HZ  # [start, end) in s
            out[side][marker] = runs[runs[:, 1] - runs[:, 0] >= REST_MIN_S]
    return out


def match(detected: np.ndarray, reference: np.ndarray, tol_s: float = TOLERANCE_S):
    """Signed error (s) of the detection nearest each reference event (NaN beyond ``tol_s``)
    and the detections inside the reference's span that match no reference event."""
    if detected.size == 0:
        return np.full(reference.size, np.nan), detected
    j = np.clip(np.searchsorted(detected, reference), 1, max(detected.size - 1, 1))
    cand = np.stack([detected[j - 1], detected[np.minimum(j, detected.size - 1)]])
    near = cand[np.argmin(np.abs(cand - reference), axis=0), np.arange(reference.size)]
    err = np.where(np.abs(near - reference) <= tol_s, near - reference, np.nan)
    inside = detected[(detected >= reference[0] - tol_s) & (detected <= reference[-1] + tol_s)]
    k = np.clip(np.searchsorted(reference, inside), 1, max(reference.size - 1, 1))
    d = np.minimum(np.abs(reference[k] - inside), np.abs(reference[k - 1] - inside))
    return err, inside[d > tol_s]


@dataclass
class Score:
    """One event kind of one foot."""

    n_reference: int
    n_matched: int
    unmatched: np.ndarray  #: times of detections the reference lacks
    n_irregular: int  #: of those, inside irregular reference strides (not false)
    errors_ms: np.ndarray  #: signed errors of the matched ones

    @property
    def n_false(self) -> int:
        return int(self.unmatched.size - self.n_irregular)

    @property
    def median_abs_ms(self) -> float:
        return float(np.median(np.abs(self.errors_ms)))

    @property
    def p95_abs_ms(self) -> float:
        return float(np.percentile(np.abs(self.errors_ms), 95))

    @property
    def bias_ms(self) -> float:
        return float(np.mean(self.errors_ms))


@dataclass
class FootScore:
    heel_strike: Score
    toe_off: Score
    n_strides: int
    n_strides_found: int
    axis: np.ndarray
    dominance: float
    skewness: float


def irregular_strides(ref: Reference, factor: float = IRREGULAR) -> np.ndarray:
    """(k, 2) [pre_ic, ic] of the reference strides longer than ``factor`` x the median."""
    d = ref.strides[:, 2] - ref.strides[:, 0]
    return ref.strides[d > factor * np.median(d)][:, [0, 2]]


def score_foot(events, ref: Reference, tol_s: float = TOLERANCE_S) -> tuple[Score, Score, int]:
    """Heel-strike and toe-off scores of one foot, and the number of strides found."""
    irregular = irregular_strides(ref)
    scores = []
    errs = {}
    for kind, det, refv in (
        ("hs", events.heel_strike_s, ref.heel_strike),
        ("to", events.toe_off_s, ref.toe_off),
    ):
        err, unmatched = match(det, refv, tol_s)
        errs[kind] = dict(zip(np.round(refv, 6), err, strict=True))
        inside = (
            (unmatched[:, None] > irregular[None, :, 0] + tol_s)
            & (unmatched[:, None] < irregular[None, :, 1] - tol_s)
        ).any(axis=1)
        ok = np.isfinite(err)
        scores.append(Score(refv.size, int(ok.sum()), unmatched, int(inside.sum()), 1000 * err[ok]))
    found = sum(
        np.isfinite(errs["hs"][round(a, 6)])
        and np.isfinite(errs["to"][round(b, 6)])
        and np.isfinite(errs["hs"][round(c, 6)])
        for a, b, c in ref.strides
    )
    return scores[0], scores[1], int(found)


def validate(data: Path = DATA, detector=None) -> dict[tuple[str, str], FootScore]:
    """Scores per (file, foot) with the sagittal axis estimated from the gyroscope."""
    from gaitdash.core.foot import detect_foot_events

    refs = load_reference(data)
    out = {}
    for name in FILES:
        t, gyro = load_imu(data / name)
        for side in ("left", "right"):
            fe = detect_foot_events(t, gyro_rad_s=gyro[side], detector=detector)
            hs, to, found = score_foot(fe.events, refs[side])
            out[(name, side)] = FootScore(
                hs, to, len(refs[side].strides), found, fe.axis, fe.dominance, fe.skewness
            )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    args = ap.parse_args()
    if not args.data.is_dir():
        print(f"no data at {args.data}", file=sys.stderr)
        return 1
    results = validate(args.data)
    print(
        f"tolerance {1000 * TOLERANCE_S:.0f} ms; errors = detection - motion capture; "
        "axis estimated from the gyroscope (no calibration)"
    )
    head = (
        f"{'file':28s} {'foot':5s} {'event':5s} {'ref':>4s} {'match':>5s} {'false':>5s} "
        f"{'irr.':>4s} {'med|e|':>7s} {'p95|e|':>7s} {'bias':>7s}"
    )
    print(head)
    for (name, side), r in results.items():
        for kind, s in (("HS", r.heel_strike), ("TO", r.toe_off)):
            print(
                f"{name:28s} {side:5s} {kind:5s} {s.n_reference:4d} {s.n_matched:5d} "
                f"{s.n_false:5d} {s.n_irregular:4d} {s.median_abs_ms:7.1f} "
                f"{s.p95_abs_ms:7.1f} {s.bias_ms:7.1f}"
            )
        print(
            f"{'':28s} {side:5s} strides found {r.n_strides_found}/{r.n_strides} "
            f"({100 * r.n_strides_found / r.n_strides:.0f} %); axis {np.round(r.axis, 3)} "
            f"(dominance {r.dominance:.2f}, pitch skewness {r.skewness:.2f})"
        )
    print(
        f"ms; 'irr.' = detections inside reference strides longer than {IRREGULAR:g} x the "
        "median (not counted as false). Motion-capture evidence for those strides:"
    )
    refs = load_reference(args.data)
    rest = load_rest(args.data)
    for side in ("left", "right"):
        for a, b in irregular_strides(refs[side]):
            heel = rest[side]["FCC"]
            inner = heel[(heel[:, 0] > a + TOLERANCE_S) & (heel[:, 1] < b - TOLERANCE_S)]
            spans = ", ".join(f"{x:.2f}-{y:.2f} s" for x, y in inner) or "none"
            print(
                f"  {side} stride {a:.2f}-{b:.2f} s ({b - a:.2f} s): heel marker at rest "
                f"(< {REST_SPEED_M_S:g} m/s for >= {REST_MIN_S:g} s): {spans} (one stance "
                "expected; more are contacts missing from the reference)"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
