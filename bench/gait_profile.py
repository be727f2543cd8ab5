"""Gait Profile Score of the simulator's presets against the default adult band.

``.venv/bin/python bench/gait_profile.py [--seed 0] [--duration 60]``: for the presets normal,
stiff_knee and crouch, the GVS per variable and side, GPS per side and overall, against
Schreiber 2019 comfortable (referenced to standing, the adult default) and its absolute
counterpart; then the reference subjects' own leave-one-out GVS and GPS.
"""

from __future__ import annotations

import argparse

from gaitdash.core.analysis import analyze
from gaitdash.lab.simulate import simulate_walk
from gaitdash.services import normative
from gaitdash.services.stored_analysis import curves_payload

PRESETS = ("normal", "stiff_knee", "crouch")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=60.0)
    args = p.parse_args()
    refs = [
        normative.reference("schreiber2019", "comfortable"),
        normative.reference("schreiber2019", "comfortable_absolute"),
    ]
    curves = {
        pr: curves_payload(
            analyze(simulate_walk(duration_s=args.duration, preset=pr, seed=args.seed).recording())
        )
        for pr in PRESETS
    }
    for ref in refs:
        print(f"\n== {normative.band_caption(ref)} [{ref.id}:{ref.condition}]")
        first = True
        for pr in PRESETS:
            gp = normative.gait_profile(ref, curves[pr])
            if first:
                print("variables:", ", ".join(gp["variables"]))
                first = False
            g = gp["gps"]
            print(
                f"{pr:11s} GPS right {g['right']:5.2f}  left {g['left']:5.2f}  "
                f"overall {gp['overall']:5.2f} deg"
            )
            for side in ("right", "left"):
                cells = "  ".join(f"{v[:12]:>12s} {x:5.2f}" for v, x in gp["gvs"][side].items())
                print(f"   GVS {side:5s} {cells}")
        loo = ref.gps_reference
        print(f"reference subjects, {loo['method']}:")
        print(
            f"   GPS overall {loo['gps']['mean']:.2f} ± {loo['gps']['sd']:.2f} (n = "
            f"{loo['gps']['n']}), per side {loo['gps_side']['mean']:.2f} ± "
            f"{loo['gps_side']['sd']:.2f}"
        )
        for v, s in loo["gvs"].items():
            print(
                f"   GVS {v:22s} {s['mean']:5.2f} ± {s['sd']:.2f}  median {s['median']:.2f} "
                f"[{s['q1']:.2f}, {s['q3']:.2f}]"
            )
    for cond in ("young", "older"):
        loo = normative.reference("fukuchi2018", cond).gps_reference
        print(
            f"\nFukuchi 2018 {cond} (absolute, side-averaged curves): LOO GPS "
            f"{loo['gps']['mean']:.2f} ± {loo['gps']['sd']:.2f} (n = {loo['gps']['n']})"
        )


if __name__ == "__main__":
    main()
