"""Stride length, speed, clearance and foot angles of foot-worn IMUs against known truths.

1. **gaitmap example** (``../shared/data/gaitmap_example``; real NilsPod foot IMUs, 204.8 Hz,
   acc m/s², gyro deg/s): the true stride length of each of the 57 motion-capture strides
   is the horizontal displacement of the calcaneus marker between the two stances
   (``position_sample.csv``: per stride, from its ``min_vel`` sample to the next, in m;
   checked to 1 mm against the ``L_FCC``/``R_FCC`` trajectories of ``mocap_sample.csv``).
   That displacement is the one between the stance after ``pre_ic`` and the stance after
   ``ic``, i.e. the heel-strike-to-heel-strike stride of :func:`stride_parameters`. Scored
   twice: with the reference events (``pre_ic``, ``tc``, ``ic``) as stride borders, and
   end to end with our own events (``detect_foot_events`` + ``segment_cycles``), each
   detected cycle matched to the reference stride whose two heel strikes are both within
   80 ms. The frame of ``imu_sample.csv`` does not matter (gravity and the sagittal axis
   are found from the data); ``imu_sample_not_rotated.csv`` gives the same figures.
2. **OpenShoe closed loop** (``../shared/data/openshoe_loop/square2.mat``): the IMU traces
   a ~0.3 m square twice and stops at its start. The rate is 100 Hz (the repository's
   ``Ts = 1/100``; read at 250 Hz the loop is 0.39 m long and closes at 5 %). Not walking:
   |gyro| stays below 2.1 rad/s and |acc| below 12 m/s², so the foot-walking stance
   thresholds call nearly everything stance; it is run with OpenShoe-like strict ones
   (``OPENSHOE_SETTINGS``). Distance = sum of the horizontal displacements between
   consecutive stances; end-point error = horizontal distance first to last stance.
3. **Synthetic foot** (:mod:`gaitdash.lab.footpath`): 60 s, 100 Hz, stride length
   1.3 ± 0.1 m, a random mounting, heading 30°; noiseless and with gyro 0.5 °/s and acc
   0.02 m/s² white noise plus constant biases (0.3, -0.2, 0.4 °/s; 0.03, -0.02, 0.04
   m/s²).
4. **Simulation** (:func:`gaitdash.lab.simulate.simulate_walk`, the forward-kinematic
   walk: whole body, both feet, random mountings, a 90° turn; 60 s at 100 Hz, presets
   normal / stiff-knee / crouch, seeds 0-2): the true stride length of each stride is the
   horizontal displacement of the foot sensor between mid-stance of the two stances.
   Noiseless, and with ``REALISTIC_IMU_NOISE`` (gyro 0.5 °/s white noise and 0.5 °/s SD
   bias per axis, acc 0.02 m/s² noise and 0.1 m/s² SD bias; orientation noise 0.2°).
   Strides bordered by the true heel strikes, and end to end with our own events.
5. **Speed**: 30 minutes of two synthetic feet at 100 Hz, trajectory and stride parameters.

Each block is printed for the chosen drift model (variance clock, ``drift_acc_ref_m_s2 =
2``) and for plain linear-in-time de-drifting (``None``); then the sensitivity of the two
real data sets to ``drift_acc_ref_m_s2``, and, for comparison, a forward error-state Kalman
filter with ZUPT (9 states, OpenShoe's noise settings; written here, a per-sample loop) on
the same stances: its accuracy and its time per sample.

    .venv/bin/python bench/validate_strides.py [--data DIR] [--no-kalman]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "backend"))

from gaitdash.core.cycles import segment_cycles  # noqa: E402
from gaitdash.core.foot import detect_foot_events  # noqa: E402
from gaitdash.core.trajectory import (  # noqa: E402
    TrajectorySettings,
    foot_trajectory,
    stride_parameters,
)
from gaitdash.lab.footpath import synthetic_foot, synthetic_walk_events  # noqa: E402
from gaitdash.lab.simulate import (  # noqa: E402
    REALISTIC_IMU_NOISE,
    simulate_walk,
    simulated_strides,
)

DATA = ROOT.parent / "shared" / "data"
RATE_HZ = 204.8
MATCH_S = 0.08
OPENSHOE_RATE_HZ = 100.0
OPENSHOE_SETTINGS = TrajectorySettings(
    zupt_gyro_rad_s=0.02, zupt_acc_m_s2=0.1, zupt_window_s=0.1, min_stance_s=0.05
)
MODELS = {"variance clock": 2.0, "linear in time": None}


@dataclass
class Errors:
    """Signed errors (estimate - truth) of one quantity, m."""

    err: np.ndarray

    @property
    def n(self) -> int:
        return int(np.isfinite(self.err).sum())

    @property
    def median_abs(self) -> float:
        return float(np.nanmedian(np.abs(self.err)))

    @property
    def bias(self) -> float:
        return float(np.nanmean(self.err))

    @property
    def p95_abs(self) -> float:
        return float(np.nanpercentile(np.abs(self.err), 95))

    def line(self, unit: float = 100.0, name: str = "cm") -> str:
        return (
            f"n {self.n:3d}  median |err| {unit * self.median_abs:5.2f} {name}  "
            f"bias {unit * self.bias:+5.2f} {name}  p95 {unit * self.p95_abs:5.2f} {name}"
        )


# --- gaitmap --------------------------------------------------------------------------------
def load_gaitmap(data: Path, name: str = "imu_sample.csv"):
    """Time, per side (gyro rad/s, acc m/s²), the reference events and true stride lengths."""
    import pandas as pd

    frame = pd.read_csv(data / name, header=[0, 1], index_col=0)
    t = np.arange(len(frame)) / RATE_HZ
    signals = {}

    def col(side: str, kind: str) -> np.ndarray:
        return np.column_stack(
            [frame[(f"{side}_sensor", f"{kind}_{a}")].to_numpy(float) for a in "xyz"]
        )

    for side in ("left", "right"):
        signals[side] = (np.radians(col(side, "gyr")), col(side, "acc"))
    events = pd.read_csv(data / "stride_events_sample.csv")
    pos = pd.read_csv(data / "position_sample.csv")
    ref = {}
    for side in ("left", "right"):
        e = events[events["foot"] == side].sort_values("s_id")
        p = pos[pos.iloc[:, 0] == f"{side}_sensor"].groupby("s_id").tail(1).sort_values("s_id")
        length = np.hypot(p["pos_x"].to_numpy(), p["pos_y"].to_numpy())
        ref[side] = {
            "pre_ic": e["pre_ic"].to_numpy(int),
            "tc": e["tc"].to_numpy(int),
            "ic": e["ic"].to_numpy(int),
            "length_m": length,
        }
    return t, signals, ref


def validate_gaitmap(data: Path, drift_acc_ref_m_s2: float | None = 2.0, name="imu_sample.csv"):
    """Errors of the stride length with reference and with detected borders, and the strides."""
    t, signals, ref = load_gaitmap(data, name)
    cfg = TrajectorySettings(drift_acc_ref_m_s2=drift_acc_ref_m_s2)
    with_ref, detected, strides = [], [], {}
    for side, (gyr, acc) in signals.items():
        r = ref[side]
        tr = foot_trajectory(t, gyr, acc, settings=cfg)
        sp = stride_parameters(tr, r["pre_ic"], r["ic"], r["tc"])
        with_ref.append(sp.stride_length_m - r["length_m"])
        strides[side] = sp
        fe = detect_foot_events(t, gyro_rad_s=gyr)
        cyc = segment_cycles(side, t, fe.events.heel_strike_idx, fe.events.toe_off_idx)
        acc_c = cyc.only_accepted()
        sp_d = stride_parameters(tr, acc_c.start_idx, acc_c.end_idx, fe.events.toe_off_idx)
        # match each detected stride to the reference stride with both heel strikes near
        tol = round(MATCH_S * RATE_HZ)
        da = np.abs(acc_c.start_idx[:, None] - r["pre_ic"][None, :])
        db = np.abs(acc_c.end_idx[:, None] - r["ic"][None, :])
        hit = (da <= tol) & (db <= tol)
        k = np.argmax(hit, axis=1)
        ok = hit[np.arange(k.size), k]
        detected.append(sp_d.stride_length_m[ok] - r["length_m"][k[ok]])
    return Errors(np.concatenate(with_ref)), Errors(np.concatenate(detected)), strides


# --- OpenShoe -------------------------------------------------------------------------------
def validate_openshoe(data: Path, drift_acc_ref_m_s2: float | None = 2.0):
    """(end-point error m, distance m) of the closed loop."""
    import scipy.io

    u = scipy.io.loadmat(data / "square2.mat")["u"]
    acc, gyr = u[:3].T, u[3:].T
    t = np.arange(acc.shape[0]) / OPENSHOE_RATE_HZ
    cfg = replace(OPENSHOE_SETTINGS, drift_acc_ref_m_s2=drift_acc_ref_m_s2)
    tr = foot_trajectory(t, gyr, acc, settings=cfg)
    st = tr.stance.astype(np.int8)
    starts = np.flatnonzero(np.diff(np.concatenate([[0], st])) == 1)
    p = tr.position_m[starts, :2]
    distance = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    return float(np.linalg.norm(p[-1] - p[0])), distance


# --- synthetic ------------------------------------------------------------------------------
def synthetic(
    noisy: bool,
    drift_acc_ref_m_s2: float | None = 2.0,
    seed: int = 3,
    orientation_source: str = "gyro",
):
    """Errors of stride length, clearance (m) and foot angles (deg) on the synthetic foot."""
    from scipy.spatial.transform import Rotation

    t, hs, to = synthetic_walk_events(60.0, 100.0)
    rng = np.random.default_rng(seed)
    length = 1.3 + 0.1 * rng.standard_normal(to.size)
    k = 1.0 if noisy else 0.0
    foot = synthetic_foot(
        t,
        hs,
        to,
        stride_length_m=length,
        heading_deg=30.0,
        mounting=Rotation.from_euler("xyz", [100, 20, -30], degrees=True),
        gyro_noise_rad_s=k * np.radians(0.5),
        acc_noise_m_s2=k * 0.02,
        gyro_bias_rad_s=k * np.radians([0.3, -0.2, 0.4]),
        acc_bias_m_s2=k * np.array([0.03, -0.02, 0.04]),
        seed=seed,
    )
    tr = foot_trajectory(
        t,
        foot.gyro_rad_s,
        foot.acc_m_s2,
        foot.quaternions,
        settings=TrajectorySettings(
            drift_acc_ref_m_s2=drift_acc_ref_m_s2, orientation_source=orientation_source
        ),
    )
    truth = foot.stride_truth()
    sp = stride_parameters(tr, truth["start_idx"], truth["end_idx"], foot.toe_off_idx)
    # true pitch at the samples the events fall on (the first heel strike is from rest)
    to_in = foot.toe_off_idx[np.searchsorted(foot.toe_off_idx, truth["start_idx"])]
    return {
        "stride_length": Errors(sp.stride_length_m - truth["stride_length_m"]),
        "clearance": Errors(sp.clearance_m - truth["clearance_m"]),
        "foot_angle_hs": Errors((sp.foot_angle_hs_deg - foot.pitch_deg[truth["start_idx"]])[1:]),
        "foot_angle_to": Errors(sp.foot_angle_to_deg - foot.pitch_deg[to_in]),
    }


# --- simulation: the forward-kinematic walk ----------------------------------------------------
SIM_PRESETS = ("normal", "stiff_knee", "crouch")


def simulation(noisy: bool, preset: str = "normal", seed: int = 0):
    """Errors of stride length, speed and clearance on one simulated walk: with the true
    heel strikes as borders, and with detected events and cycles (matched within 80 ms)."""
    walk = simulate_walk(
        duration_s=60.0,
        seed=seed,
        preset=preset,
        turns=((35.0, 90.0, 2.5),),
        **(REALISTIC_IMU_NOISE if noisy else {"noise_deg": 0.0}),
    )
    t = walk.time_s
    out: dict[str, list] = {"stride_length": [], "speed": [], "clearance": [], "detected": []}
    tol = round(MATCH_S * walk.settings.sampling_rate_hz)
    for side in ("right", "left"):
        s = f"{side}_foot"
        truth = walk.strides[side]
        tr, sp = simulated_strides(walk, side)
        out["stride_length"].append(sp.stride_length_m - truth["stride_length_m"])
        out["speed"].append(sp.speed_m_s - truth["speed_m_s"])
        out["clearance"].append(sp.clearance_m - truth["clearance_m"])
        fe = detect_foot_events(t, gyro_rad_s=walk.gyro[s])
        cyc = segment_cycles(side, t, fe.events.heel_strike_idx, fe.events.toe_off_idx)
        cyc = cyc.only_accepted()
        sp_d = stride_parameters(tr, cyc.start_idx, cyc.end_idx, fe.events.toe_off_idx)
        da = np.abs(cyc.start_idx[:, None] - truth["start_idx"][None, :])
        db = np.abs(cyc.end_idx[:, None] - truth["end_idx"][None, :])
        hit = (da <= tol) & (db <= tol)
        k = np.argmax(hit, axis=1)
        ok = hit[np.arange(k.size), k]
        out["detected"].append(sp_d.stride_length_m[ok] - truth["stride_length_m"][k[ok]])
    return {key: Errors(np.concatenate(v)) for key, v in out.items()}


def simulation_report() -> None:
    """Print the simulation block: per preset, seeds 0-2 pooled, noiseless and noisy."""
    for noisy in (False, True):
        label = "realistic noise" if noisy else "noiseless"
        for preset in SIM_PRESETS:
            runs = [simulation(noisy, preset, seed) for seed in range(3)]
            pooled = {k: Errors(np.concatenate([r[k].err for r in runs])) for k in runs[0]}
            print(
                f"simulation {label:15s} {preset:10s}: "
                f"stride length {pooled['stride_length'].line()}"
            )
            print(f"{'':39s}speed         {pooled['speed'].line(100, 'cm/s')}")
            print(f"{'':39s}clearance     {pooled['clearance'].line()}")
            print(f"{'':39s}own events    {pooled['detected'].line()}")


# --- comparison: a forward error-state Kalman filter with ZUPT -------------------------------
def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def eskf_positions(
    t: np.ndarray,
    gyr: np.ndarray,
    acc: np.ndarray,
    stance: np.ndarray,
    sigma_acc_m_s2: float = 0.5,
    sigma_gyro_rad_s: float = np.radians(0.5),
    sigma_zupt_m_s: float = 0.01,
) -> np.ndarray:
    """Positions (n, 3) of a forward ESKF (position, velocity, attitude errors; feedback at
    every ZUPT sample), the structure of OpenShoe's ``ZUPTaidedINS`` with its noise settings."""
    from scipy.spatial.transform import Rotation

    n = t.size
    g = float(np.median(np.linalg.norm(acc[stance], axis=1)))
    up = acc[:20].mean(axis=0)
    up /= np.linalg.norm(up)
    axis = np.cross(up, [0.0, 0.0, 1.0])
    s = np.linalg.norm(axis)
    rot = np.eye(3)
    if s > 1e-9:
        rot = Rotation.from_rotvec(axis / s * np.arctan2(s, up[2])).as_matrix()
    p, v = np.zeros(3), np.zeros(3)
    cov = np.diag([1e-10] * 6 + [np.radians(0.1) ** 2] * 3)
    h = np.zeros((3, 9))
    h[:, 3:6] = np.eye(3)
    r_zupt = np.eye(3) * sigma_zupt_m_s**2
    f_mat, q = np.eye(9), np.zeros((9, 9))
    pos = np.zeros((n, 3))
    for k in range(1, n):
        dt = t[k] - t[k - 1]
        rot = rot @ Rotation.from_rotvec(0.5 * (gyr[k] + gyr[k - 1]) * dt).as_matrix()
        f = rot @ acc[k]
        a = f - np.array([0.0, 0.0, g])
        p = p + v * dt + 0.5 * a * dt * dt
        v = v + a * dt
        f_mat[0:3, 3:6] = np.eye(3) * dt
        f_mat[3:6, 6:9] = -_skew(f) * dt
        q[3:6, 3:6] = np.eye(3) * (sigma_acc_m_s2 * dt) ** 2
        q[6:9, 6:9] = np.eye(3) * (sigma_gyro_rad_s * dt) ** 2
        cov = f_mat @ cov @ f_mat.T + q
        if stance[k]:
            gain = cov @ h.T @ np.linalg.inv(h @ cov @ h.T + r_zupt)
            dx = gain @ v
            p, v = p - dx[0:3], v - dx[3:6]
            rot = Rotation.from_rotvec(-dx[6:9]).as_matrix() @ rot
            cov = (np.eye(9) - gain @ h) @ cov
            cov = 0.5 * (cov + cov.T)
        pos[k] = p
    return pos


def kalman_comparison(data: Path) -> None:
    """Print the forward ESKF's figures on gaitmap and OpenShoe (same stances as ours)."""
    import scipy.io

    gm = data / "gaitmap_example"
    if (gm / "position_sample.csv").is_file():
        t, signals, ref = load_gaitmap(gm)
        errs, took, n = [], 0.0, 0
        for side, (gyr, acc) in signals.items():
            tr = foot_trajectory(t, gyr, acc)
            tic = time.perf_counter()
            pos = eskf_positions(t, gyr, acc, tr.stance)
            took, n = took + time.perf_counter() - tic, n + t.size
            tr_k = replace(tr, position_m=pos, valid=np.ones(t.size, bool))
            r = ref[side]
            sp = stride_parameters(tr_k, r["pre_ic"], r["ic"], r["tc"])
            errs.append(sp.stride_length_m - r["length_m"])
        us = 1e6 * took / n
        print(f"gaitmap, reference borders : stride length {Errors(np.concatenate(errs)).line()}")
        print(
            f"  {us:.0f} us a sample: 30 min of two feet at 100 Hz would take "
            f"{us * 2 * 180000 / 1e6:.0f} s (forward pass only; an RTS pass adds a second loop)"
        )
    os_ = data / "openshoe_loop" / "square2.mat"
    if os_.is_file():
        u = scipy.io.loadmat(os_)["u"]
        acc, gyr = u[:3].T, u[3:].T
        t = np.arange(acc.shape[0]) / OPENSHOE_RATE_HZ
        tr = foot_trajectory(t, gyr, acc, settings=OPENSHOE_SETTINGS)
        pos = eskf_positions(t, gyr, acc, tr.stance)
        starts = np.flatnonzero(np.diff(np.concatenate([[0], tr.stance.astype(np.int8)])) == 1)
        p = pos[starts, :2]
        dist = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
        end = float(np.linalg.norm(p[-1] - p[0]))
        print(
            f"openshoe loop              : end point {100 * end:.1f} cm after {dist:.2f} m "
            f"= {100 * end / dist:.2f} % of the distance"
        )


def speed(duration_s: float = 1800.0, sampling_rate_hz: float = 100.0) -> tuple[float, float]:
    """Wall-clock and CPU seconds (best of three) for trajectory + stride parameters of two feet."""
    feet = []
    for phase in (0.0, 0.5):
        t, hs, to = synthetic_walk_events(duration_s, sampling_rate_hz, phase=phase)
        feet.append(synthetic_foot(t, hs, to, gyro_noise_rad_s=0.01, acc_noise_m_s2=0.02))
    wall = cpu = np.inf
    for _ in range(3):  # best of three: the machine is shared
        tic, cpu0 = time.perf_counter(), time.process_time()
        for f in feet:
            tr = foot_trajectory(f.time_s, f.gyro_rad_s, f.acc_m_s2)
            stride_parameters(tr, f.heel_strike_idx[:-1], f.heel_strike_idx[1:], f.toe_off_idx)
        wall = min(wall, time.perf_counter() - tic)
        cpu = min(cpu, time.process_time() - cpu0)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--no-kalman", action="store_true", help="skip the Kalman comparison")
    args = ap.parse_args()
    gm = args.data / "gaitmap_example"
    os_ = args.data / "openshoe_loop"
    for model, ref in MODELS.items():
        print(f"== drift model: {model} (drift_acc_ref_m_s2={ref})")
        if (gm / "position_sample.csv").is_file():
            with_ref, det, strides = validate_gaitmap(gm, ref)
            print(f"gaitmap, reference borders : stride length {with_ref.line()}")
            print(f"gaitmap, detected events   : stride length {det.line()}")
            if ref == 2.0:
                for side, sp in strides.items():
                    print(
                        f"  {side}: speed {np.nanmedian(sp.speed_m_s):.2f} m/s, clearance "
                        f"{100 * np.nanmedian(sp.clearance_m):.1f} cm, foot angle at HS "
                        f"{np.nanmedian(sp.foot_angle_hs_deg):+.1f} deg, at TO "
                        f"{np.nanmedian(sp.foot_angle_to_deg):+.1f} deg (medians)"
                    )
        if (os_ / "square2.mat").is_file():
            end, dist = validate_openshoe(os_, ref)
            print(
                f"openshoe loop              : end point {100 * end:.1f} cm after "
                f"{dist:.2f} m = {100 * end / dist:.2f} % of the distance"
            )
        for noisy in (False, True):
            r = synthetic(noisy, ref)
            label = "noisy    " if noisy else "noiseless"
            print(f"synthetic {label}        : stride length {r['stride_length'].line()}")
            print(f"                             clearance     {r['clearance'].line()}")
            print(f"                             foot angle HS {r['foot_angle_hs'].line(1, 'deg')}")
            print(f"                             foot angle TO {r['foot_angle_to'].line(1, 'deg')}")
    print("== simulation (forward-kinematic walk, variance clock)")
    simulation_report()
    r = synthetic(True, orientation_source="quaternion")["stride_length"]
    print(f"synthetic noisy, the true orientation instead of the gyroscope: {r.line()}")
    print("== sensitivity to drift_acc_ref_m_s2 (real data)")
    for ref in (0.5, 1.0, 2.0, 4.0, 10.0, 20.0):
        parts = [f"{ref:5.1f} m/s²:"]
        if (gm / "position_sample.csv").is_file():
            with_ref, _, _ = validate_gaitmap(gm, ref)
            parts.append(
                f"gaitmap median |err| {100 * with_ref.median_abs:.2f} cm, "
                f"bias {100 * with_ref.bias:+.2f} cm"
            )
        if (os_ / "square2.mat").is_file():
            end, dist = validate_openshoe(os_, ref)
            parts.append(f"openshoe end point {100 * end / dist:.2f} %")
        print("  ".join(parts))
    if not args.no_kalman:
        print("== for comparison: forward error-state Kalman filter with ZUPT (9 states)")
        kalman_comparison(args.data)
    wall, cpu = speed()
    print(
        f"speed: 30 min of two feet at 100 Hz in {wall:.2f} s wall-clock, "
        f"{cpu:.2f} s CPU (best of 3)"
    )


if __name__ == "__main__":
    main()
