"""The simulated rigid-joint experiment (paper Section 3, Tables 7-9), its statistics, the
two-IMU joint angles, and the ``gaitdash validate-joint`` command."""

from __future__ import annotations

import csv
import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from gaitdash.core.stats import icc_a1, lins_ccc, lins_ccc_ci, rmse
from gaitdash.lab import validation as V
from gaitdash.lab.rig import POSTURES_DEG, REPRESENTATIONS, random_setup
from scipy.spatial.transform import Rotation

REPS = tuple(REPRESENTATIONS)
I0 = int(np.flatnonzero(POSTURES_DEG == 0)[0])
NONZERO = [p for p in range(9) if p != I0]


@pytest.fixture(scope="module")
def default():
    """The default run of the command: 2 sessions x 20 trials, seed 0, default errors."""
    return V.validate_joint()


@pytest.fixture(scope="module")
def ideal():
    return V.validate_joint(2, 4, 0, V.SensorErrorModel.ideal())


# --- no sensor error: the paper's Section 5.1 ------------------------------------------------
def test_without_sensor_error_every_angle_is_exact(ideal):
    assert ideal.rmse.values.shape == (4, 3, 9)
    assert np.all(ideal.rmse.values < 1e-9)
    assert np.all(ideal.rmse.maximum < 1e-9)


def test_without_sensor_error_alpha_concordance_is_one_and_the_rest_is_undefined(ideal):
    c = ideal.ccc
    np.testing.assert_allclose(c.values[:, 0][:, NONZERO], 1.0, atol=1e-12)
    np.testing.assert_allclose(c.overall[:, 0], 1.0, atol=1e-12)
    np.testing.assert_allclose(c.minimum[:, 0], 1.0, atol=1e-12)
    assert np.isnan(c.values[:, :, I0]).all()  # rest-to-rest: no movement to agree on
    # beta, gamma: measured 0 = reference 0 at every posture: 0/0, reported as NaN
    assert np.isnan(c.values[:, 1:]).all() and np.isnan(c.overall[:, 1:]).all()
    assert np.isnan(c.minimum[:, 1:]).all()


def test_without_sensor_error_the_retest_agrees_perfectly_on_alpha_only(ideal):
    i = ideal.icc
    np.testing.assert_allclose(i.icc[:, 0], 1.0, atol=1e-12)
    np.testing.assert_allclose(i.ci_low[:, 0], 1.0, atol=1e-12)
    assert np.isnan(i.icc[:, 1:]).all() and np.isnan(i.ci_low[:, 1:]).all()


# --- the default error model: the paper's Section 5.2 ----------------------------------------
def test_default_alpha_is_accurate_to_about_a_degree(default):
    assert default.n_sessions == 2 and default.n_trials == 20
    assert default.rmse.n_trials == {j: 10 for j in REPS}
    alpha = default.rmse.values[:, 0]
    assert alpha.max() < 2.0
    assert alpha.max() > 0.1  # there is an error to measure
    assert np.all(default.ccc.values[:, 0][:, NONZERO] >= 0.98)
    assert np.all(default.ccc.minimum[:, 0] >= 0.98)
    assert np.all(default.ccc.overall[:, 0] >= 0.98)


def test_default_secondary_planes_err_more_than_alpha(default):
    mx = default.rmse.maximum
    for j, name in enumerate(REPS):
        assert mx[j, 1] > mx[j, 0] and mx[j, 2] > mx[j, 0], (name, mx[j])
    assert mx[:, 1:].max() > 2.0  # "several degrees"
    # errors grow away from the calibration posture
    at_rest = default.rmse.values[:, 1:, I0]
    extreme = default.rmse.values[:, 1:, [0, 8]].max(axis=2)
    assert np.all(extreme > 5 * at_rest)


def test_default_beta_gamma_concordance_is_zero_against_a_zero_reference(default):
    assert np.all(default.ccc.values[:, 1:][:, :, NONZERO] == 0.0)
    assert np.isnan(default.ccc.ci_low[:, 1:]).all()  # Lin's CI needs a varying reference


def test_default_test_retest(default):
    i = default.icc
    assert i.n_sessions == 2 and i.n_subjects == {j: 90 for j in REPS}
    assert np.all(i.icc[:, 0] >= 0.99)
    assert np.all(i.ci_low[:, 0] >= 0.99)
    assert np.all(np.isfinite(i.icc)) and np.all(i.icc <= 1.0)
    assert np.all((i.ci_low <= i.icc + 1e-12) & (i.icc <= i.ci_high + 1e-12))
    assert np.all(i.icc[:, 1:] < i.icc[:, :1])  # the secondary planes repeat less well


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_paper_finding_holds_for_other_rigs_and_devices(seed):
    v = V.validate_joint(2, 6, seed)
    mx = v.rmse.maximum
    assert mx[:, 0].max() < 2.0
    assert np.all(v.ccc.minimum[:, 0] >= 0.98)
    assert np.all(mx[:, 1:].max(axis=1) > mx[:, 0])
    assert np.all(v.icc.icc[:, 0] >= 0.99)


def test_heading_inconsistency_shows_in_the_secondary_planes_only():
    model = dataclasses.replace(V.SensorErrorModel.ideal(), heading_device_deg=3.0)
    v = V.validate_joint(1, 2, 5, model)
    assert v.rmse.maximum[:, 0].max() < 0.3
    assert v.rmse.maximum[:, 1:].max() > 1.0


def test_accelerometer_errors_show_in_alpha():
    m = dataclasses.replace(V.SensorErrorModel.ideal(), acc_scale=0.01, acc_bias_g=0.01)
    v = V.validate_joint(1, 2, 5, m)
    assert v.rmse.maximum[:, 0].max() > 0.2


# --- determinism and structure ---------------------------------------------------------------
def test_same_seed_same_tables_other_seed_other_tables():
    a, b, c = (V.validate_joint(2, 4, s) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.rmse.values, b.rmse.values)
    np.testing.assert_array_equal(a.icc.icc, b.icc.icc)
    assert not np.allclose(a.rmse.values, c.rmse.values)


def test_more_trials_keep_the_first_ones():
    short = V.simulate_joint_experiment(2, 4, seed=3)
    long = V.simulate_joint_experiment(2, 6, seed=3)
    for j in REPS:
        np.testing.assert_array_equal(long.angles[j][:, :2], short.angles[j])


def test_experiment_layout():
    exp = V.simulate_joint_experiment(2, 5, seed=1)
    assert exp.trials == {"J1": (0, 2, 4), "J4": (0, 2, 4), "J2": (1, 3), "J3": (1, 3)}
    assert exp.angles["J1"].shape == (2, 3, 9, 3) and exp.angles["J2"].shape == (2, 2, 9, 3)
    np.testing.assert_array_equal(exp.postures_deg, POSTURES_DEG)
    np.testing.assert_array_equal(exp.reference[:, 0], POSTURES_DEG)
    assert not exp.reference[:, 1:].any()
    with pytest.raises(ValueError):
        exp.angles["J1"][0, 0, 0, 0] = 1.0  # results are read-only
    with pytest.raises(dataclasses.FrozenInstanceError):
        exp.seed = 2


@pytest.mark.parametrize("kw", [{"sessions": 0}, {"trials": 1}, {"trials": 2.5}])
def test_bad_experiment_sizes(kw):
    with pytest.raises(ValueError):
        V.simulate_joint_experiment(**kw)


def test_error_model_checks_and_helpers():
    with pytest.raises(ValueError, match="acc_bias_g"):
        V.SensorErrorModel(acc_bias_g=-1)
    with pytest.raises(ValueError):
        V.SensorErrorModel(window_s=0.001)
    assert V.SensorErrorModel.ideal().is_ideal
    assert V.SensorErrorModel().scaled(0.0).is_ideal
    assert not V.SensorErrorModel().is_ideal
    assert V.SensorErrorModel().samples(10.0) == 500  # 10 s at the paper's 50 Hz


def test_measurement_model_without_error_returns_the_truth():
    truth = Rotation.random(20, rng=2)
    dev = V._draw_device(np.random.default_rng(0), V.SensorErrorModel.ideal())
    got = V._measure(
        dev, truth, np.zeros(20), 5, V.SensorErrorModel.ideal(), np.random.default_rng(1)
    )
    assert np.degrees((got.inv() * truth).magnitude()).max() < 1e-9


def test_window_average_is_markleys():
    q = Rotation.random(50, rng=4).as_quat(scalar_first=True)
    q[::3] *= -1  # sign-safe
    mean = Rotation.from_quat(V._markley_mean(q[None])[0], scalar_first=True)
    ref = Rotation.from_quat(q, scalar_first=True).mean()
    assert np.degrees((mean.inv() * ref).magnitude()) < 1e-9


def test_white_noise_is_averaged_out_over_the_window():
    model = dataclasses.replace(V.SensorErrorModel.ideal(), acc_noise_g=0.01, mag_noise=0.02)
    truth = Rotation.random(30, rng=5)
    dev = V._draw_device(np.random.default_rng(0), V.SensorErrorModel.ideal())
    rng = np.random.default_rng(3)
    one = V._measure(dev, truth, np.zeros(30), 1, model, rng)
    many = V._measure(dev, truth, np.zeros(30), 500, model, rng)
    e1 = np.degrees((one.inv() * truth).magnitude()).mean()
    e500 = np.degrees((many.inv() * truth).magnitude()).mean()
    assert e500 < e1 / 10  # ~ 1/sqrt(500)


# --- the statistics against core/stats.py, on a hand-built experiment -------------------------
def _hand_experiment(angles: dict[str, np.ndarray]) -> V.JointExperiment:
    n_s, n_t = angles["J1"].shape[:2]
    ref = np.column_stack([POSTURES_DEG, np.zeros(9), np.zeros(9)])
    return V.JointExperiment(
        POSTURES_DEG,
        ref,
        angles,
        {j: tuple(range(n_t)) for j in REPS},
        n_s,
        2 * n_t,
        0,
        V.SensorErrorModel(),
        random_setup(np.random.default_rng(0)),
    )


def test_tables_are_the_core_statistics_of_the_right_samples():
    rng = np.random.default_rng(11)
    ref = np.column_stack([POSTURES_DEG, np.zeros(9), np.zeros(9)])
    angles = {j: ref + rng.normal(0, [0.5, 2.0, 3.0], (2, 3, 9, 3)) for j in REPS}
    v = V.joint_validation(_hand_experiment(angles))
    a = angles["J3"]  # (sessions, trials, postures, angles)
    for p in range(9):
        for k in range(3):
            assert v.rmse.values[2, k, p] == pytest.approx(
                np.sqrt(np.mean((a[0, :, p, k] - ref[p, k]) ** 2)), rel=1e-12
            )
    # CCC at -40 deg: the three trials at 0 and the three at -40
    p = int(np.flatnonzero(POSTURES_DEG == -40)[0])
    x = np.r_[a[0, :, I0, 0], a[0, :, p, 0]]
    y = np.r_[np.zeros(3), np.full(3, -40.0)]
    want = lins_ccc_ci(x, y)
    assert v.ccc.values[2, 0, p] == pytest.approx(want.ccc, rel=1e-12)
    assert v.ccc.ci_low[2, 0, p] == pytest.approx(want.ci_low, rel=1e-12)
    assert v.ccc.ci_high[2, 0, p] == pytest.approx(want.ci_high, rel=1e-12)
    assert v.ccc.overall[2, 0] == pytest.approx(
        lins_ccc(a[0, :, :, 0].ravel(), np.tile(POSTURES_DEG, 3)), rel=1e-12
    )
    assert v.ccc.minimum[2, 0] == pytest.approx(np.nanmin(v.ccc.values[2, 0]), rel=1e-12)
    # beta against its zero reference: Lin's CCC is exactly 0
    assert v.ccc.values[2, 1, p] == 0.0 == lins_ccc(a[0, :, [I0, p], 1].ravel(), np.zeros(6))
    # ICC: one row per (trial, posture), one column per session
    for k in range(3):
        table = np.array([[a[s, t, q, k] for s in range(2)] for t in range(3) for q in range(9)])
        want = icc_a1(table)
        assert v.icc.icc[2, k] == pytest.approx(want.icc, rel=1e-12)
        assert v.icc.ci_low[2, k] == pytest.approx(want.ci_low, rel=1e-12)
        assert v.icc.ci_high[2, k] == pytest.approx(want.ci_high, rel=1e-12)
    assert v.rmse.maximum[2, 1] == pytest.approx(v.rmse.values[2, 1].max())


@pytest.mark.filterwarnings("ignore:The inplace keyword")
def test_icc_table_against_pingouin():
    pg = pytest.importorskip("pingouin")
    pd = pytest.importorskip("pandas")
    rng = np.random.default_rng(5)
    ref = np.column_stack([POSTURES_DEG, np.zeros(9), np.zeros(9)])
    angles = {
        j: ref + rng.normal(0, 1.0, (2, 2, 9, 3)) + rng.normal(0, 1, (1, 1, 9, 3)) for j in REPS
    }
    v = V.joint_validation(_hand_experiment(angles))
    a = angles["J2"][:, :, :, 2]
    long = pd.DataFrame(
        {
            "subject": np.tile(np.arange(18), 2),
            "session": np.repeat([1, 2], 18),
            "value": np.r_[a[0].ravel(), a[1].ravel()],
        }
    )
    res = pg.intraclass_corr(long, targets="subject", raters="session", ratings="value")
    row = res[res["Type"].isin(["ICC2", "ICC(A,1)"])].iloc[0]
    assert v.icc.icc[1, 2] == pytest.approx(row["ICC"], abs=1e-9)
    lo, hi = row["CI95"] if "CI95" in row.index else row["CI95%"]
    assert v.icc.ci_low[1, 2] == pytest.approx(lo, abs=0.006)
    assert v.icc.ci_high[1, 2] == pytest.approx(hi, abs=0.006)


def test_degenerate_statistics_are_nan_not_a_crash():
    ref = np.column_stack([POSTURES_DEG, np.zeros(9), np.zeros(9)])
    angles = {j: np.broadcast_to(ref, (2, 2, 9, 3)).copy() for j in REPS}
    angles["J1"][:, :, :, 1] += 1e-13  # round-off is not an error
    angles["J2"][0, 0, 3, 2] = 0.5  # one gamma error: CCC 0 against the zero reference
    v = V.joint_validation(_hand_experiment(angles))
    assert np.isnan(v.ccc.values[0, 1]).all() and np.isnan(v.icc.icc[0, 1])
    p = 3
    assert v.ccc.values[1, 2, p] == 0.0 and np.isnan(v.ccc.ci_low[1, 2, p])
    assert np.isfinite(v.icc.icc[1, 2])
    assert v.rmse.values[1, 2, p] == pytest.approx(0.5 / np.sqrt(2))


def test_single_session_has_no_retest():
    v = V.validate_joint(1, 2, 0)
    assert v.icc is None
    assert any("two sessions" in n for n in v.notes)
    with pytest.raises(ValueError):
        V.joint_validation(V.simulate_joint_experiment(1, 2, 0), session=1)


def test_agreement_table():
    rng = np.random.default_rng(2)
    ref = rng.normal(0, 20, (200, 3))
    est = ref + rng.normal(0, 1, (200, 3))
    t = V.agreement(est, ref)
    for k in range(3):
        assert t.rmse[k] == pytest.approx(rmse(est[:, k], ref[:, k]))
        assert t.ccc[k] == pytest.approx(lins_ccc(est[:, k], ref[:, k]))
        assert t.icc[k] == pytest.approx(icc_a1(np.column_stack([est[:, k], ref[:, k]])).icc)
        assert t.ccc_ci_low[k] < t.ccc[k] < t.ccc_ci_high[k]
    assert t.n_samples == 200
    with pytest.raises(ValueError):
        V.agreement(est[:, :2], ref[:, :2])


# --- joint angles of two IMUs ------------------------------------------------------------------
def test_two_segment_angles_are_the_jcs_of_the_relative_orientation():
    rng = np.random.default_rng(8)
    q1 = Rotation.random(300, rng=9)
    cardan = np.column_stack(
        [rng.uniform(-170, 170, 300), rng.uniform(-80, 80, 300), rng.uniform(-170, 170, 300)]
    )
    q2 = q1 * Rotation.from_euler("YXZ", cardan, degrees=True)  # intrinsic y, x', z''
    got = V.two_segment_angles(q1, q2)
    np.testing.assert_allclose(got[:, 0], -cardan[:, 0], atol=1e-9)  # knee flexion sign
    np.testing.assert_allclose(got[:, 1:], cardan[:, 1:], atol=1e-9)
    # the same for a common rotation of both (global frame does not matter)
    g = Rotation.random(rng=3)
    np.testing.assert_allclose(V.two_segment_angles(g * q1, g * q2), got, atol=1e-9)


# --- the command line ------------------------------------------------------------------------
def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", "validate-joint", *map(str, args)],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_prints_and_writes_the_three_tables(tmp_path):
    proc = run("--trials", 4, "--seed", 2, "--out", tmp_path / "v")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for title in ("Table 8 - RMSE", "Table 9 - Lin's CCC", "Table 7 - test-retest ICC(A,1)"):
        assert title in out
    for j in REPS:
        assert f"\n{j} " in out
    assert "Max" in out and "Min" in out and "95% CI" in out
    files = {p.name for p in (tmp_path / "v").iterdir()}
    assert files == {"rmse.csv", "ccc.csv", "icc.csv", "tables.txt"}
    with open(tmp_path / "v" / "rmse.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 12 and rows[0]["representation"] == "J1" and rows[0]["angle"] == "alpha"
    assert list(rows[0])[2:] == ["80", "60", "40", "20", "0", "-20", "-40", "-60", "-80", "max"]
    v = V.validate_joint(2, 4, 2)
    assert float(rows[5]["-80"]) == pytest.approx(v.rmse.values[1, 2, 8], rel=1e-5)
    with open(tmp_path / "v" / "ccc.csv") as f:
        ccc = list(csv.DictReader(f))
    assert ccc[0]["0"] == "nan" and float(ccc[0]["min"]) >= 0.98
    with open(tmp_path / "v" / "icc.csv") as f:
        icc = list(csv.DictReader(f))
    assert float(icc[0]["icc"]) >= 0.99 and icc[0]["n_sessions"] == "2"
    assert (tmp_path / "v" / "tables.txt").read_text(encoding="utf-8").strip() in out


def test_cli_ideal_single_session():
    proc = run("--ideal", "--sessions", 1, "--trials", 2)
    assert proc.returncode == 0, proc.stderr
    assert "ideal" in proc.stdout and "needs --sessions 2" in proc.stdout


@pytest.mark.parametrize(
    "args, words",
    [
        (("--sessions", 0), ("--sessions", "between 1")),
        (("--trials", "abc"), ("--trials", "whole number")),
        (("--trials", 1), ("--trials",)),
        (("--seed", -3), ("--seed",)),
        (("--bogus",), ("unrecognized", "--bogus")),
        (("--trials",), ("--trials", "expected one argument")),
    ],
)
def test_cli_bad_options_give_one_error_line(args, words, capsys):
    from gaitdash.cli import main

    try:
        status = main(["validate-joint", *map(str, args)])
    except SystemExit as exc:  # argparse's own errors exit
        status = exc.code
    out, err = capsys.readouterr()
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert out == ""


def test_cli_unknown_option_in_a_real_process():
    proc = run("--trials", 2, "--bogus")
    assert proc.returncode == 2 and proc.stdout == ""
    want = "error: validate-joint: unrecognized arguments: --bogus"
    assert proc.stderr.strip().splitlines() == [want]


def test_cli_out_that_is_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    proc = run("--trials", 2, "--sessions", 1, "--out", tmp_path / "f")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
