"""Pooling the cycles of several walks (core/pooling.py) against numpy by hand."""

import numpy as np
import pytest
from gaitdash.core.analysis import analyze
from gaitdash.core.pooling import cycle_records, pool_curves, pool_side, pooled_summary
from gaitdash.lab.simulate import simulate_walk


def _cycles(rng, n, offset, stride_s):
    """n fake accepted cycles: two angles, Table 6 KFE3 and stride times around given values."""
    out = []
    for _ in range(n):
        out.append(
            {
                "side": "right",
                "accepted": True,
                "start_s": 0.0,
                "end_s": stride_s,
                "reason": "",
                "angles": ["knee_flexion", "hip_flexion"],
                "curves": rng.normal(offset, 3.0, (2, 101)),
                "parameters": {
                    "KFE3": float(rng.normal(60 + offset, 2)),
                    "stride_time_s": float(rng.normal(stride_s, 0.02)),
                    "cadence_steps_per_min": None,  # filled below
                },
            }
        )
    for c in out:
        c["parameters"]["cadence_steps_per_min"] = 120.0 / c["parameters"]["stride_time_s"]
    return out


def test_pooled_mean_and_sd_are_over_the_union_of_cycles_not_the_walk_means():
    rng = np.random.default_rng(3)
    a, b = _cycles(rng, 5, 0.0, 1.0), _cycles(rng, 20, 10.0, 1.3)
    pooled = pool_curves(a + b)
    knee = np.vstack([c["curves"][0] for c in a + b])
    assert pooled["knee_flexion"]["n"] == 25
    np.testing.assert_allclose(pooled["knee_flexion"]["mean"], knee.mean(axis=0))
    np.testing.assert_allclose(pooled["knee_flexion"]["sd"], knee.std(axis=0, ddof=1))
    # not the mean of the two walks' means (5 and 20 cycles weigh differently)
    of_means = 0.5 * (knee[:5].mean(axis=0) + knee[5:].mean(axis=0))
    assert np.abs(pooled["knee_flexion"]["mean"] - of_means).mean() > 2.0

    t6, st, n = pool_side(a + b)
    kfe3 = np.array([c["parameters"]["KFE3"] for c in a + b])
    assert t6["KFE3"].mean == pytest.approx(kfe3.mean(), abs=1e-6)
    assert t6["KFE3"].sd == pytest.approx(kfe3.std(ddof=1), abs=1e-6)
    stride = np.array([c["parameters"]["stride_time_s"] for c in a + b])
    # cadence as for one walk: 120 / the mean stride time, SD of the per-cycle cadence
    assert st["cadence_steps_per_min"].mean == pytest.approx(120 / stride.mean(), abs=1e-5)
    assert st["cadence_steps_per_min"].sd == pytest.approx((120 / stride).std(ddof=1), abs=1e-5)
    assert n == {"KFE3": 25, "stride_time_s": 25, "cadence_steps_per_min": 25}


def test_a_missing_value_is_left_out_and_counted():
    rng = np.random.default_rng(4)
    cyc = _cycles(rng, 6, 0.0, 1.1)
    cyc[2]["parameters"]["KFE3"] = None
    t6, _, n = pool_side(cyc)
    kept = [c["parameters"]["KFE3"] for c in cyc if c["parameters"]["KFE3"] is not None]
    assert n["KFE3"] == 5 and t6["KFE3"].mean == pytest.approx(np.mean(kept), abs=1e-6)


def test_one_walk_pooled_is_that_walks_own_analysis():
    """The cycle records of one analysis, pooled, give back its own curves and summary."""
    res = analyze(simulate_walk(duration_s=25, seed=5).recording())
    recs = cycle_records(res)
    for side, r in res.sides.items():
        acc = [c for c in recs if c["side"] == side and c["accepted"]]
        assert len(acc) == r.cycles.n_accepted
        assert [c["cycle_index"] for c in recs if c["side"] == side] == list(
            range(r.cycles.reason.size)
        )
        pooled = pool_curves(acc)
        np.testing.assert_allclose(
            pooled["knee_flexion"]["mean"], r.curves[f"{side}_knee_flexion"].mean(axis=0)
        )
        np.testing.assert_allclose(
            [c["parameters"]["KFE3"] for c in acc], r.table6["KFE3"], rtol=0, atol=1e-12
        )
    summary, _ = pooled_summary(
        {s: [c for c in recs if c["side"] == s and c["accepted"]] for s in res.sides},
        {s: [c for c in recs if c["side"] == s and not c["accepted"]] for s in res.sides},
    )
    own = res.summary()
    for side in res.sides:
        for pid in ("KFE3", "HFE1"):
            assert summary.sides[side].table6[pid] == own.sides[side].table6[pid]
        for pid in ("cadence_steps_per_min", "stride_time_s", "stance_percent"):
            assert summary.sides[side].spatiotemporal[pid] == own.sides[side].spatiotemporal[pid]
        assert summary.sides[side].cycles == own.sides[side].cycles
    assert summary.symmetry_index_percent == own.symmetry_index_percent
