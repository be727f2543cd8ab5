"""Table 6 of the paper computed from true events by plain loops: an independent
implementation to check the core's parameters against (degrees)."""

import itertools

import numpy as np


def table6_reference(t, angles, side, hs, to):
    """Plain-loop Table 6 from true events: an independent implementation for the test."""
    out = {k: [] for k in ("HFE1", "HFE2", "HFE3", "KFE1", "KFE2", "KFE3", "AFE1", "AFE2", "AFE3")}
    for a, b in itertools.pairwise(hs):
        c = to[(to > a) & (to < b)][0]
        st = (t >= a) & (t <= c)
        sw = (t >= c) & (t <= b)
        early = (t >= a) & (t <= a + (c - a) / 2)
        hip, knee, ank = (
            angles[f"{side}_{j}"] for j in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion")
        )
        out["HFE1"].append(hip[st].max())
        out["HFE2"].append(hip[st].min())
        out["HFE3"].append(hip[sw].max())
        out["KFE1"].append(knee[early].max())
        out["KFE2"].append(knee[st].min())
        out["KFE3"].append(knee[sw].max())
        out["AFE1"].append(ank[early].min())
        out["AFE2"].append(ank[st].max())
        out["AFE3"].append(ank[sw].min())
    return {k: np.array(v) for k, v in out.items()}
