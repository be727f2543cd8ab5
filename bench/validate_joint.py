"""Speed of ``validate-joint`` and the dfjimu figures (two fused IMUs against optical truth).

    .venv/bin/python bench/validate_joint.py

Prints the time of the default simulated experiment (2 sessions x 20 trials) and, when
../shared/data holds the dfjimu files and ``ahrs`` is installed, RMSE / CCC / ICC(A,1) per
angle for data_{1D,2D,3D}_01.mat (Madgwick 6-axis, gain 0.033, with and without removing
the gyroscope bias measured over the still start).
"""

from __future__ import annotations

import time
from pathlib import Path

from gaitdash.lab.validation import dfjimu_validation, validate_joint

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "dfjimu_weygers_kok_2020"


def main() -> None:
    tic = time.perf_counter()
    validate_joint()
    print(
        f"validate_joint (2 sessions x 20 trials, 10 s windows at 50 Hz): "
        f"{time.perf_counter() - tic:.2f} s"
    )
    try:
        import ahrs  # noqa: F401
    except ImportError:
        print("ahrs is not installed: no dfjimu figures")
        return
    if not DATA.is_dir():
        print(f"{DATA} is not present: no dfjimu figures")
        return
    from gaitdash.cli.validate import load_dfjimu_mat

    print(
        f"{'file':8} {'bias':>7} {'angle':6} {'ref SD':>7} {'RMSE':>6} {'CCC':>7} "
        f"{'ICC(A,1)':>9} {'95% CI':>15} {'glitches':>9} {'s':>5}"
    )
    for name in ("1D", "2D", "3D"):
        rec = load_dfjimu_mat(DATA / f"data_{name}_01.mat")
        for remove in (True, False):
            tic = time.perf_counter()
            v = dfjimu_validation(rec, remove_gyro_bias=remove)
            dt = time.perf_counter() - tic
            a = v.agreement
            for k, angle in enumerate(a.angles):
                bias = "removed" if remove else "kept"
                print(
                    f"{name:8} {bias:>7} {angle:6} {a.reference_sd[k]:7.1f} "
                    f"{a.rmse[k]:6.2f} {a.ccc[k]:7.3f} {a.icc[k]:9.3f} "
                    f"{a.icc_ci_low[k]:7.3f}-{a.icc_ci_high[k]:.3f} {v.n_glitches:9d} {dt:5.2f}"
                )


if __name__ == "__main__":
    main()
