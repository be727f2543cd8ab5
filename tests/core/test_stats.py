"""Tests of gaitdash.core.stats: RMSE, Lin's CCC and ICCs vs published and independent values."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from gaitdash.core.stats import (
    CCCResult,
    ICCResult,
    icc_1,
    icc_a1,
    icc_c1,
    lins_ccc,
    lins_ccc_ci,
    rmse,
)
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

#: Shrout & Fleiss (1979), Table 2: 6 targets (rows) rated by 4 judges (columns).
SHROUT_FLEISS = np.array(
    [
        [9, 2, 5, 8],
        [6, 1, 3, 2],
        [8, 4, 6, 8],
        [7, 1, 2, 6],
        [10, 5, 6, 9],
        [6, 2, 4, 7],
    ],
    dtype=float,
)

#: our function -> pingouin ``Type`` labels (older pingouin: ICC1/2/3; newer: ICC(1,1)/(A,1)/(C,1)).
PINGOUIN_TYPE = {
    icc_1: ("ICC1", "ICC(1,1)"),
    icc_a1: ("ICC2", "ICC(A,1)"),
    icc_c1: ("ICC3", "ICC(C,1)"),
}
ICC_FUNCS = list(PINGOUIN_TYPE)

#: pingouin rounds CI95 to 2 decimals.
PG_CI_TOL = 0.005 + 1e-9

#: pingouin's own pandas deprecation noise, not ours.
quiet_pingouin = pytest.mark.filterwarnings("ignore:The inplace keyword:DeprecationWarning")


@pytest.fixture(scope="module")
def pg():
    """pingouin, imported only by the tests that use it (it is slow to import: ~2 s)."""
    import pingouin

    return pingouin


def _pingouin_rows(pg, data: np.ndarray) -> dict:
    """pingouin.intraclass_corr of a wide (n, k) array, as {our function: its result row}."""
    import pandas as pd

    n, k = data.shape
    long = pd.DataFrame(
        {
            "target": np.repeat(np.arange(n), k),
            "rater": np.tile(np.arange(k), n),
            "score": data.ravel(),
        }
    )
    table = pg.intraclass_corr(data=long, targets="target", raters="rater", ratings="score")
    out = {}
    for func, names in PINGOUIN_TYPE.items():
        rows = table[table["Type"].isin(names)]
        assert len(rows) == 1, f"pingouin has no single row named {names}: {table['Type'].tolist()}"
        out[func] = rows.iloc[0]
    return out


def _random_ratings(seed: int, n: int, k: int, subject_sd: float, rater_sd: float) -> np.ndarray:
    """Ratings = subject effect + rater offset + noise (unit SD), in arbitrary units."""
    rng = np.random.default_rng(seed)
    subject = rng.normal(50.0, subject_sd, size=(n, 1))
    rater = rng.normal(0.0, rater_sd, size=(1, k))
    return subject + rater + rng.normal(0.0, 1.0, size=(n, k))


RANDOM_SETS = [
    # (seed, n subjects, k raters, subject SD, rater SD)
    (1, 10, 2, 3.0, 1.0),  # IMU vs reference, good agreement
    (2, 15, 3, 1.0, 2.0),  # large rater offsets: ICC(A,1) << ICC(C,1)
    (3, 8, 5, 0.3, 0.2),  # weak subject effect
    (4, 30, 2, 0.0, 0.0),  # pure noise: ICCs near 0 or negative
    (5, 3, 2, 2.0, 0.5),  # tiny sample
]


# --------------------------------------------------------------------------- ICC: published values


def test_shrout_fleiss_table2_published_values():
    # Shrout & Fleiss (1979) report ICC(1,1) = .17, ICC(2,1) = .29, ICC(3,1) = .71.
    assert icc_1(SHROUT_FLEISS).icc == pytest.approx(0.17, abs=0.005)
    assert icc_a1(SHROUT_FLEISS).icc == pytest.approx(0.29, abs=0.005)
    assert icc_c1(SHROUT_FLEISS).icc == pytest.approx(0.71, abs=0.005)


def test_shrout_fleiss_table2_f_tests_and_sizes():
    # one-way: F = BMS / WMS on (n-1, n(k-1)); two-way: F = BMS / EMS on (n-1, (n-1)(k-1)).
    one = icc_1(SHROUT_FLEISS)
    assert (one.df1, one.df2, one.n_subjects, one.n_raters) == (5, 18, 6, 4)
    # Shrout & Fleiss Table 2 (2 decimals): BMS = 11.24, WMS = 6.26, EMS = 1.02;
    # the tolerances cover the rounding of the published mean squares.
    assert one.f_value == pytest.approx(11.24 / 6.26, abs=0.003)
    for res in (icc_a1(SHROUT_FLEISS), icc_c1(SHROUT_FLEISS)):
        assert (res.df1, res.df2) == (5, 15)
        assert res.f_value == pytest.approx(11.24 / 1.02, abs=0.07)


# --------------------------------------------------------------------------- ICC: vs pingouin


def _assert_matches_pingouin(pg, data: np.ndarray, ci_tol: float) -> None:
    ref = _pingouin_rows(pg, data)
    for func in ICC_FUNCS:
        ours = func(data)
        row = ref[func]
        name = func.__name__
        assert ours.icc == pytest.approx(row["ICC"], abs=1e-6), name
        assert ours.f_value == pytest.approx(row["F"], rel=1e-9), name
        assert ours.df1 == row["df1"] and ours.df2 == row["df2"], name
        assert ours.p_value == pytest.approx(row["pval"], abs=1e-9), name
        low, high = row["CI95"]
        assert ours.ci_low == pytest.approx(low, abs=ci_tol), name
        assert ours.ci_high == pytest.approx(high, abs=ci_tol), name
        assert (ours.n_subjects, ours.n_raters) == data.shape


@quiet_pingouin
@pytest.mark.parametrize("params", RANDOM_SETS, ids=lambda p: f"seed{p[0]}-{p[1]}x{p[2]}")
def test_icc_matches_pingouin_random(pg, params):
    _assert_matches_pingouin(pg, _random_ratings(*params), PG_CI_TOL)


@quiet_pingouin
def test_icc_matches_pingouin_shrout_fleiss(pg):
    _assert_matches_pingouin(pg, SHROUT_FLEISS, PG_CI_TOL)


@quiet_pingouin
@pytest.mark.parametrize(
    "data", [SHROUT_FLEISS, _random_ratings(*RANDOM_SETS[1])], ids=["shrout_fleiss", "random"]
)
def test_icc_ci_matches_unrounded_pingouin(pg, data, monkeypatch):
    # Stronger than the 2-decimal comparison: switch pingouin's CI rounding off.
    if "round.column.CI95" not in pg.options:
        pytest.skip("this pingouin version cannot un-round its CI95")
    monkeypatch.setitem(pg.options, "round.column.CI95", None)
    _assert_matches_pingouin(pg, data, 1e-9)


# --------------------------------------------------------------------------- ICC: properties


@pytest.mark.parametrize("func", ICC_FUNCS, ids=lambda f: f.__name__)
@pytest.mark.parametrize("params", RANDOM_SETS, ids=lambda p: f"seed{p[0]}")
def test_icc_ci_brackets_estimate_and_nests(func, params):
    data = _random_ratings(*params)
    r50, r95, r99 = (func(data, confidence=c) for c in (0.50, 0.95, 0.99))
    for r in (r50, r95, r99):
        assert r.ci_low <= r.icc <= r.ci_high
    assert r99.ci_low < r95.ci_low < r50.ci_low
    assert r50.ci_high < r95.ci_high < r99.ci_high


@pytest.mark.parametrize("func", ICC_FUNCS, ids=lambda f: f.__name__)
def test_icc_invariant_to_units_and_order(func):
    data = _random_ratings(7, 12, 3, 2.0, 0.7)
    base = func(data)
    rng = np.random.default_rng(0)
    # degrees -> radians plus an offset: same ICC, same CI
    scaled = func(np.radians(data) + 3.0)
    # reordering subjects and raters changes nothing
    shuffled = func(data[rng.permutation(12)][:, rng.permutation(3)])
    for other in (scaled, shuffled):
        assert other.icc == pytest.approx(base.icc, abs=1e-10)
        assert other.ci_low == pytest.approx(base.ci_low, abs=1e-9)
        assert other.ci_high == pytest.approx(base.ci_high, abs=1e-9)
        assert other.p_value == pytest.approx(base.p_value, rel=1e-6, abs=1e-15)


def test_rater_offset_lowers_agreement_not_consistency():
    data = _random_ratings(8, 20, 2, 3.0, 0.0)
    biased = data + np.array([0.0, 4.0])  # the IMU reads 4 units high
    assert icc_c1(biased).icc == pytest.approx(icc_c1(data).icc, abs=1e-10)
    assert icc_a1(biased).icc < icc_a1(data).icc - 0.2
    assert icc_1(biased).icc < icc_1(data).icc - 0.2


def test_icc_perfect_agreement_is_one():
    data = np.array([[1.0, 1.0], [2.0, 2.0], [4.0, 4.0]])
    for func in ICC_FUNCS:
        res = func(data)
        assert (res.icc, res.ci_low, res.ci_high) == (1.0, 1.0, 1.0)
        assert res.f_value == np.inf and res.p_value == 0.0


def test_icc_a1_with_pure_offset_has_finite_ci():
    # no residual at all, but rater 2 reads 1 unit high: consistency 1, agreement < 1
    data = np.array([[1.0, 2.0], [2.0, 3.0], [5.0, 6.0]])
    assert icc_c1(data).icc == 1.0
    res = icc_a1(data)
    # MSR = 2*var_sample(row means 1.5, 2.5, 5.5) = 2*(13/3)=26/3, MSC = 3*0.5=1.5, MSE = 0
    msr, msc = 26 / 3, 1.5
    assert res.icc == pytest.approx(msr / (msr + 2 * msc / 3), abs=1e-12)
    assert -1.0 < res.ci_low < res.icc < res.ci_high < 1.0


def test_icc_result_is_frozen():
    res = icc_a1(SHROUT_FLEISS)
    assert isinstance(res, ICCResult)
    assert [f.name for f in dataclasses.fields(res)] == [
        "icc", "ci_low", "ci_high", "f_value", "df1", "df2", "p_value", "n_subjects", "n_raters",
    ]  # fmt: skip
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.icc = 0.0  # type: ignore[misc]


@pytest.mark.parametrize("func", ICC_FUNCS, ids=lambda f: f.__name__)
@pytest.mark.parametrize(
    "bad, match",
    [
        ([[1.0, 2.0], [np.nan, 3.0]], "NaN"),
        ([[1.0, 2.0], [np.inf, 3.0]], "infinite"),
        ([[1.0, 2.0, 3.0]], "2 subjects"),
        ([[1.0], [2.0], [3.0]], "2 raters"),
        ([1.0, 2.0, 3.0], "2-D"),
        (np.ones((2, 2, 2)), "2-D"),
        (np.empty((0, 2)), "empty"),
        ([[3.0, 3.0], [3.0, 3.0]], "undefined"),
        ([["a", "b"], ["c", "d"]], "numbers"),
    ],
)
def test_icc_rejects_bad_input(func, bad, match):
    with pytest.raises(ValueError, match=match):
        func(bad)


@pytest.mark.parametrize("func", ICC_FUNCS, ids=lambda f: f.__name__)
@pytest.mark.parametrize("confidence", [0.0, 1.0, 95, -0.5])
def test_icc_rejects_bad_confidence(func, confidence):
    with pytest.raises(ValueError, match="confidence"):
        func(SHROUT_FLEISS, confidence=confidence)


# --------------------------------------------------------------------------- Lin's CCC

X5 = np.array([1.0, 2.0, 3.0, 4.0, 5.0])


def test_ccc_hand_examples():
    # x = 1..5: mean 3, population variance (4+1+0+1+4)/5 = 2.
    # y = x + 1: s_xy = 2, s_y^2 = 2, (3-4)^2 = 1 -> 2*2 / (2+2+1) = 0.8
    assert lins_ccc(X5, X5 + 1) == pytest.approx(0.8, abs=1e-12)
    # y = x: 2*2 / (2+2+0) = 1
    assert lins_ccc(X5, X5) == pytest.approx(1.0, abs=1e-12)
    # y = 2x: mean 6, s_y^2 = 4*2 = 8, s_xy = 2*2 = 4, (3-6)^2 = 9
    #   -> 2*4 / (2 + 8 + 9) = 8/19 = 0.421052...
    assert lins_ccc(X5, 2 * X5) == pytest.approx(8 / 19, abs=1e-12)
    # reversed: y = 6 - x has mean 3, s_xy = -2 -> -4/4 = -1
    assert lins_ccc(X5, 6 - X5) == pytest.approx(-1.0, abs=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_ccc_matches_independent_formula(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 200))
    x = rng.normal(10, 3, n)
    y = 0.8 * x + rng.normal(1.5, 2, n)
    cov = np.cov(x, y, bias=True)
    sx, sy = np.sqrt(cov[0, 0]), np.sqrt(cov[1, 1])
    r = np.corrcoef(x, y)[0, 1]
    expected = 2 * r * sx * sy / (sx**2 + sy**2 + (x.mean() - y.mean()) ** 2)
    assert lins_ccc(x, y) == pytest.approx(expected, abs=1e-12)
    assert lins_ccc_ci(x, y).ccc == pytest.approx(expected, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(
        np.float64,
        st.tuples(st.integers(3, 40), st.just(2)),
        elements=st.floats(-1e3, 1e3, allow_nan=False),
    )
)
def test_ccc_properties(xy):
    x, y = xy[:, 0], xy[:, 1]
    assume(x.std() > 1e-3 and y.std() > 1e-3)
    c = lins_ccc(x, y)
    r = np.corrcoef(x, y)[0, 1]
    assert c == pytest.approx(lins_ccc(y, x), abs=1e-12)  # symmetric
    assert abs(c) <= abs(r) + 1e-12  # concordance never exceeds correlation
    # a common change of units leaves it unchanged
    assert lins_ccc(2.5 * x - 7, 2.5 * y - 7) == pytest.approx(c, abs=1e-9)


def _lin_var_z_literal(x, y):
    """The Lin (1989/2000) variance of atanh(ccc), written exactly as published (with r)."""
    n = x.size
    mx, my = x.mean(), y.mean()
    sx, sy = x.std(), y.std()  # population SDs
    r = np.corrcoef(x, y)[0, 1]
    c = 2 * np.mean((x - mx) * (y - my)) / (sx**2 + sy**2 + (mx - my) ** 2)
    u = (mx - my) / np.sqrt(sx * sy)
    return c, (
        (1 - r**2) * c**2 / ((1 - c**2) * r**2)
        + 2 * c**3 * (1 - c) * u**2 / (r * (1 - c**2) ** 2)
        - c**4 * u**4 / (2 * r**2 * (1 - c**2) ** 2)
    ) / (n - 2)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("confidence", [0.90, 0.95])
def test_ccc_ci_matches_literal_lin_formula(seed, confidence):
    rng = np.random.default_rng(100 + seed)
    x = rng.normal(0, 1, 40)
    y = rng.uniform(0.3, 1.5) * x + rng.normal(rng.uniform(-1, 1), rng.uniform(0.2, 1), 40)
    c, var_z = _lin_var_z_literal(x, y)
    zq = {0.90: 1.6448536269514722, 0.95: 1.959963984540054}[confidence]
    half = zq * np.sqrt(var_z)
    res = lins_ccc_ci(x, y, confidence=confidence)
    assert res.ccc == pytest.approx(c, abs=1e-12)
    assert res.ci_low == pytest.approx(np.tanh(np.arctanh(c) - half), abs=1e-10)
    assert res.ci_high == pytest.approx(np.tanh(np.arctanh(c) + half), abs=1e-10)
    assert res.n == 40


def _bivariate(rng, n):
    """Samples of a bivariate normal whose population CCC is exactly 0.8.

    mean (10, 11), SDs (2, 2.5), correlation 0.9:
    CCC = 2 * 0.9 * 2 * 2.5 / (2^2 + 2.5^2 + (10 - 11)^2) = 9 / 11.25 = 0.8.
    """
    mean = np.array([10.0, 11.0])
    sd = np.array([2.0, 2.5])
    rho = 0.9
    cov = np.array([[sd[0] ** 2, rho * sd[0] * sd[1]], [rho * sd[0] * sd[1], sd[1] ** 2]])
    xy = rng.multivariate_normal(mean, cov, size=n)
    return xy[..., 0], xy[..., 1]


TRUE_CCC = 0.8


def test_ccc_ci_contains_estimate():
    rng = np.random.default_rng(11)
    for n in (5, 20, 100):
        res = lins_ccc_ci(*_bivariate(rng, n))
        assert res.ci_low < res.ccc < res.ci_high
        assert -1.0 <= res.ci_low and res.ci_high <= 1.0


def test_ccc_ci_narrows_with_n():
    rng = np.random.default_rng(12)
    widths = []
    for n in (30, 300, 3000):
        res = lins_ccc_ci(*_bivariate(rng, n))
        widths.append(res.ci_high - res.ci_low)
    assert widths[0] > widths[1] > widths[2]
    # width shrinks roughly like 1/sqrt(n): a 10x larger sample, ~3.2x narrower
    assert 2.0 < widths[1] / widths[2] < 5.0


def test_ccc_ci_covers_truth_large_sample():
    res = lins_ccc_ci(*_bivariate(np.random.default_rng(13), 5000))
    assert res.ci_low < TRUE_CCC < res.ci_high
    assert res.ci_high - res.ci_low < 0.03  # asymptotic SE ~ 0.005 at n = 5000
    assert res.n == 5000


def test_ccc_ci_coverage_rate():
    # 400 samples of n = 1000: a correct 95% interval covers 0.8 in ~95% of them
    # (binomial SD 1.1%); a wrong variance (e.g. off by 2x) would give ~83% or ~99.6%.
    rng = np.random.default_rng(14)
    x, y = _bivariate(rng, (400, 1000))
    results = [lins_ccc_ci(xi, yi) for xi, yi in zip(x, y, strict=True)]
    hits = [r.ci_low < TRUE_CCC < r.ci_high for r in results]
    assert 0.92 <= np.mean(hits) <= 0.98


def test_ccc_ci_level_nests():
    x, y = _bivariate(np.random.default_rng(15), 50)
    r90, r95, r99 = (lins_ccc_ci(x, y, confidence=c) for c in (0.90, 0.95, 0.99))
    assert r99.ci_low < r95.ci_low < r90.ci_low < r90.ccc
    assert r90.ccc < r90.ci_high < r95.ci_high < r99.ci_high


def test_ccc_ci_perfect_agreement_collapses():
    res = lins_ccc_ci(X5, X5)
    assert res == CCCResult(ccc=1.0, ci_low=1.0, ci_high=1.0, n=5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.ccc = 0.5  # type: ignore[misc]


@pytest.mark.parametrize(
    "x, y, match",
    [
        ([1.0, 2.0, 3.0], [1.0, 2.0], "same length"),
        ([], [], "empty"),
        ([1.0, np.nan, 3.0], [1.0, 2.0, 3.0], "NaN"),
        ([[1.0, 2.0], [3.0, 4.0]], [[1.0, 2.0], [3.0, 4.0]], "1-D"),
        ([1.0], [1.0], "at least 2"),
        ([2.0, 2.0, 2.0], [2.0, 2.0, 2.0], "undefined"),
    ],
)
def test_ccc_rejects_bad_input(x, y, match):
    with pytest.raises(ValueError, match=match):
        lins_ccc(x, y)


@pytest.mark.parametrize(
    "x, y, kwargs, match",
    [
        ([1.0, 2.0], [1.0, 3.0], {}, "at least 3"),
        ([2.0, 2.0, 2.0], [1.0, 2.0, 3.0], {}, "x is constant"),
        ([1.0, 2.0, 3.0], [5.0, 5.0, 5.0], {}, "y is constant"),
        ([1.0, 2.0, 3.0], [1.0, 3.0, 2.0], {"confidence": 1.5}, "confidence"),
        ([1.0, 2.0, 3.0], [1.0, np.inf, 2.0], {}, "infinite"),
    ],
)
def test_ccc_ci_rejects_bad_input(x, y, kwargs, match):
    with pytest.raises(ValueError, match=match):
        lins_ccc_ci(x, y, **kwargs)


def test_ccc_of_constant_estimate_is_zero():
    # An IMU output stuck at one value has no concordance (s_xy = 0), whatever its level.
    assert lins_ccc(np.full(5, 3.0), X5) == 0.0


# --------------------------------------------------------------------------- RMSE


def test_rmse_hand_value():
    # errors 0, 1, 2, 3 -> squares 0, 1, 4, 9 -> mean 3.5 -> sqrt(3.5) = 1.8708...
    value = rmse([1.0, 2.0, 3.0, 4.0], [1.0, 1.0, 1.0, 1.0])
    assert isinstance(value, float)
    assert value == pytest.approx(np.sqrt(3.5), abs=1e-12)
    assert rmse([2.0, -2.0], [0.0, 0.0]) == pytest.approx(2.0, abs=1e-12)
    assert rmse(X5, X5) == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_rmse_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(0, 10, size=(50, 9))  # e.g. 50 samples x 9 joint angles, degrees
    b = a + rng.normal(1, 3, size=a.shape)
    assert rmse(a, b) == pytest.approx(np.sqrt(np.mean((a - b) ** 2)), rel=1e-12)
    assert rmse(a, b) == pytest.approx(rmse(b, a), rel=1e-15)
    for axis in (0, 1, (0, 1)):
        np.testing.assert_allclose(
            rmse(a, b, axis=axis), np.sqrt(np.mean((a - b) ** 2, axis=axis)), rtol=1e-12
        )
    assert rmse(a, b, axis=0).shape == (9,)


@pytest.mark.parametrize(
    "est, ref, match",
    [
        ([1.0, 2.0, 3.0], [1.0, 2.0], "same shape"),
        (np.zeros((3, 1)), np.zeros(3), "same shape"),  # would broadcast: refused
        ([], [], "empty"),
        (np.zeros((0, 3)), np.zeros((0, 3)), "empty"),
        ([1.0, np.nan], [1.0, 2.0], "NaN"),
        ([1.0, 2.0], [1.0, -np.inf], "infinite"),
    ],
)
def test_rmse_rejects_bad_input(est, ref, match):
    with pytest.raises(ValueError, match=match):
        rmse(est, ref)
