"""Validation statistics for comparing the IMU system with a reference (Section 3.3).

Pure numpy/scipy: no I/O, no pandas. Every function checks its input and raises
:class:`ValueError` in plain words instead of returning NaN or dropping samples:

* :func:`rmse` - root-mean-square error, in the units of the input (e.g. degrees);
* :func:`lins_ccc` / :func:`lins_ccc_ci` - Lin's concordance correlation coefficient
  (dimensionless, -1..1) and its Fisher-z confidence interval;
* :func:`icc_a1`, :func:`icc_c1`, :func:`icc_1` - intraclass correlation coefficients
  ICC(A,1), ICC(C,1) and ICC(1) of McGraw & Wong (1996) = ICC(2,1), ICC(3,1) and
  ICC(1,1) of Shrout & Fleiss (1979), with their F tests and confidence intervals.

References
----------
Lin L. I-K. (1989) A concordance correlation coefficient to evaluate reproducibility.
Biometrics 45:255-268; correction: Biometrics (2000) 56:324-325.
McGraw K. O., Wong S. P. (1996) Forming inferences about some intraclass correlation
coefficients. Psychological Methods 1(1):30-46 (correction 1(4):390).
Shrout P. E., Fleiss J. L. (1979) Intraclass correlations: uses in assessing rater
reliability. Psychological Bulletin 86(2):420-428.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

__all__ = [
    "CCCResult",
    "ICCResult",
    "icc_1",
    "icc_a1",
    "icc_c1",
    "lins_ccc",
    "lins_ccc_ci",
    "rmse",
]


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class CCCResult:
    """Lin's CCC (dimensionless) with its confidence interval and the number of pairs."""

    ccc: float
    ci_low: float
    ci_high: float
    n: int


@dataclass(frozen=True)
class ICCResult:
    """An intraclass correlation (dimensionless) with its CI and F test.

    ``f_value`` tests H0: ICC = 0 on ``df1``, ``df2`` degrees of freedom; ``p_value`` is
    its one-sided (upper tail) p-value. ``n_subjects`` x ``n_raters`` is the data shape.
    """

    icc: float
    ci_low: float
    ci_high: float
    f_value: float
    df1: int
    df2: int
    p_value: float
    n_subjects: int
    n_raters: int


# --------------------------------------------------------------------------- checks


def _finite_array(values, name: str) -> np.ndarray:
    """``values`` as a float array; rejects empty input and NaN or infinite values."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must contain numbers only ({exc}).") from None
    if a.size == 0:
        raise ValueError(f"{name} is empty: at least one value is needed.")
    bad = np.count_nonzero(~np.isfinite(a))
    if bad:
        raise ValueError(
            f"{name} contains {bad} missing (NaN) or infinite value(s); "
            "remove or fill them before computing statistics."
        )
    return a


def _paired_1d(x, y, min_n: int) -> tuple[np.ndarray, np.ndarray]:
    """Two finite 1-D arrays of the same length, at least ``min_n`` long."""
    a = _finite_array(x, "x")
    b = _finite_array(y, "y")
    if a.ndim != 1 or b.ndim != 1:
        raise ValueError(
            f"x and y must be 1-D series of paired values, got shapes {a.shape} and {b.shape}."
        )
    if a.shape != b.shape:
        raise ValueError(
            f"x and y must have the same length (paired values), got {a.size} and {b.size}."
        )
    if a.size < min_n:
        raise ValueError(f"at least {min_n} pairs are needed, got {a.size}.")
    return a, b


def _alpha(confidence: float) -> float:
    """1 - confidence, after checking that the confidence level lies strictly in (0, 1)."""
    c = float(confidence)
    if not 0.0 < c < 1.0:
        raise ValueError(
            f"confidence must be strictly between 0 and 1 (e.g. 0.95), got {confidence}."
        )
    return 1.0 - c


# --------------------------------------------------------------------------- RMSE


def rmse(estimate, reference, axis=None):
    """Root-mean-square error ``sqrt(mean((estimate - reference)**2))``, in input units.

    ``estimate`` and ``reference`` must have exactly the same shape (no broadcasting).
    ``axis`` is passed to the mean: ``None`` gives one float over all values, an int or
    tuple gives an array (e.g. ``axis=0`` of an (n_samples, n_angles) array gives one RMSE
    per angle). Raises ``ValueError`` on a shape mismatch, on empty input and on NaN or
    infinite values (nothing is ignored silently).
    """
    est = _finite_array(estimate, "estimate")
    ref = _finite_array(reference, "reference")
    if est.shape != ref.shape:
        raise ValueError(
            f"estimate and reference must have the same shape, got {est.shape} and {ref.shape}."
        )
    out = np.sqrt(np.mean(np.square(est - ref), axis=axis))
    return float(out) if np.ndim(out) == 0 else out


# --------------------------------------------------------------------------- Lin's CCC


def _ccc_moments(x: np.ndarray, y: np.ndarray):
    """Means, population (1/n) variances and covariance of paired samples."""
    mx, my = x.mean(), y.mean()
    dx, dy = x - mx, y - my
    sxx = np.mean(dx * dx)
    syy = np.mean(dy * dy)
    sxy = np.mean(dx * dy)
    return mx, my, sxx, syy, sxy


def lins_ccc(x, y) -> float:
    """Lin's concordance correlation coefficient of paired 1-D samples (dimensionless).

    ``ccc = 2 s_xy / (s_x^2 + s_y^2 + (mean_x - mean_y)^2)`` with population (1/n)
    moments (Lin 1989). 1 is perfect agreement, 0 none, -1 perfect reversed agreement.
    It penalises both scatter (low Pearson r) and bias (offset or scale difference).
    Raises ``ValueError`` on NaNs, unequal lengths, fewer than 2 pairs, or when both
    series are the same constant (0/0).
    """
    a, b = _paired_1d(x, y, min_n=2)
    mx, my, sxx, syy, sxy = _ccc_moments(a, b)
    denom = sxx + syy + (mx - my) ** 2
    if denom == 0.0:
        raise ValueError("x and y are the same constant value: Lin's CCC is undefined (0/0).")
    return float(2.0 * sxy / denom)


def lins_ccc_ci(x, y, confidence: float = 0.95) -> CCCResult:
    """Lin's CCC of paired 1-D samples with its asymptotic confidence interval.

    The interval is built on Fisher's ``z = atanh(ccc)`` (Lin 1989, with the variance
    as corrected in Lin 2000) and transformed back with ``tanh``:

    1. population moments: means ``mx, my``, SDs ``sx, sy``, Pearson ``r = s_xy/(sx sy)``;
    2. ``ccc`` as in :func:`lins_ccc`; location shift ``u = (mx - my) / sqrt(sx sy)``;
    3. variance of z::

           var_z = 1/(n-2) * [ (1-r^2) ccc^2 / ((1-ccc^2) r^2)
                               + 2 ccc^3 (1-ccc) u^2 / (r (1-ccc^2)^2)
                               - ccc^4 u^4 / (2 r^2 (1-ccc^2)^2) ]

       evaluated in the algebraically identical form with the bias-correction factor
       ``C_b = ccc / r = 2 sx sy / (sx^2 + sy^2 + (mx-my)^2)``, which needs no division
       by ``r`` (so r = 0 is fine)::

           var_z = 1/(n-2) * [ (1-r^2) C_b^2 / (1-ccc^2)
                               + 2 ccc^2 C_b (1-ccc) u^2 / (1-ccc^2)^2
                               - ccc^2 C_b^2 u^4 / (2 (1-ccc^2)^2) ];

    4. ``z +/- z_(1-alpha/2) sqrt(var_z)``, back-transformed with ``tanh``.

    Needs at least 3 pairs and neither series constant (r undefined). When ``|ccc| = 1``
    exactly (perfect agreement) z is infinite and the interval collapses to
    ``(ccc, ccc)``; the asymptotic variance is also 0 when r = +/-1 with equal means.
    """
    alpha = _alpha(confidence)
    a, b = _paired_1d(x, y, min_n=3)
    n = a.size
    # 1. population moments
    mx, my, sxx, syy, sxy = _ccc_moments(a, b)
    if sxx == 0.0 or syy == 0.0:
        which = "x" if sxx == 0.0 else "y"
        raise ValueError(
            f"{which} is constant: Pearson r, and hence the CCC confidence interval, is undefined."
        )
    sx, sy = np.sqrt(sxx), np.sqrt(syy)
    r = float(np.clip(sxy / (sx * sy), -1.0, 1.0))
    # 2. CCC, bias-correction factor C_b and location shift u
    denom = sxx + syy + (mx - my) ** 2
    cb = 2.0 * sx * sy / denom
    ccc = float(np.clip(2.0 * sxy / denom, -1.0, 1.0))
    if abs(ccc) == 1.0:
        return CCCResult(ccc=ccc, ci_low=ccc, ci_high=ccc, n=n)
    u2 = (mx - my) ** 2 / (sx * sy)
    # 3. Lin's asymptotic variance of z = atanh(ccc), in the C_b form
    one_m_c2 = 1.0 - ccc * ccc
    var_z = (
        (1.0 - r * r) * cb * cb / one_m_c2
        + 2.0 * ccc * ccc * cb * (1.0 - ccc) * u2 / one_m_c2**2
        - ccc * ccc * cb * cb * u2 * u2 / (2.0 * one_m_c2**2)
    ) / (n - 2)
    var_z = max(float(var_z), 0.0)  # guards against -1e-17 round-off only
    # 4. normal interval on z, back-transformed
    z = np.arctanh(ccc)
    half = _st.norm.ppf(1.0 - alpha / 2.0) * np.sqrt(var_z)
    return CCCResult(
        ccc=ccc, ci_low=float(np.tanh(z - half)), ci_high=float(np.tanh(z + half)), n=n
    )


# --------------------------------------------------------------------------- ICC


def _ratings(data) -> np.ndarray:
    """An (n_subjects, k_raters) finite float array with n >= 2 and k >= 2."""
    a = _finite_array(data, "ratings")
    if a.ndim != 2:
        raise ValueError(
            f"ratings must be a 2-D table (one row per subject, one column per rater "
            f"or system), got an array with {a.ndim} dimension(s)."
        )
    n, k = a.shape
    if n < 2:
        raise ValueError(f"at least 2 subjects (rows) are needed for an ICC, got {n}.")
    if k < 2:
        raise ValueError(f"at least 2 raters (columns) are needed for an ICC, got {k}.")
    return a


def _mean_squares(a: np.ndarray):
    """Two-way ANOVA without replication: MSR (rows), MSC (columns), MSE, and MSW (one-way)."""
    n, k = a.shape
    grand = a.mean()
    row = a.mean(axis=1, keepdims=True)
    col = a.mean(axis=0, keepdims=True)
    ss_rows = k * np.sum((row - grand) ** 2)
    ss_cols = n * np.sum((col - grand) ** 2)
    ss_err = np.sum((a - row - col + grand) ** 2)  # direct, not SST - SSR - SSC
    msr = ss_rows / (n - 1)
    msc = ss_cols / (k - 1)
    mse = ss_err / ((n - 1) * (k - 1))
    msw = (ss_cols + ss_err) / (n * (k - 1))  # within-subject mean square, one-way model
    return float(msr), float(msc), float(mse), float(msw)


def _undefined(what: str) -> ValueError:
    return ValueError(
        f"the subjects do not differ and there is no {what} variation: "
        "the ICC is undefined (0/0). Check that the table holds the intended ratings."
    )


def _f_test(f_value: float, df1: int, df2: int) -> float:
    """Upper-tail p-value of an F ratio (0 for an infinite F)."""
    return 0.0 if np.isinf(f_value) else float(_st.f.sf(f_value, df1, df2))


def _f_ratio_ci(f_value: float, df1: int, df2: int, k: int, alpha: float):
    """Shrout & Fleiss CI of ICC(1,1)/ICC(3,1) from the observed F on (df1, df2) df.

    ``F_L = F / F_(1-a/2)(df1, df2)``, ``F_U = F * F_(1-a/2)(df2, df1)``,
    bounds ``(F_L - 1) / (F_L + k - 1)`` and ``(F_U - 1) / (F_U + k - 1)``.
    """
    if np.isinf(f_value):
        return 1.0, 1.0
    f_low = f_value / _st.f.ppf(1.0 - alpha / 2.0, df1, df2)
    f_high = f_value * _st.f.ppf(1.0 - alpha / 2.0, df2, df1)
    return float((f_low - 1.0) / (f_low + k - 1.0)), float((f_high - 1.0) / (f_high + k - 1.0))


def icc_a1(data, confidence: float = 0.95) -> ICCResult:
    """ICC(A,1): two-way random effects, absolute agreement, single rater (dimensionless).

    ``data`` is (n_subjects, k_raters), e.g. one column for the IMU and one for the
    reference system, in any units. This is ICC(A,1) of McGraw & Wong (1996) = ICC(2,1)
    of Shrout & Fleiss (1979); a systematic offset between raters lowers it.

    1. two-way ANOVA mean squares MSR (subjects), MSC (raters), MSE (residual);
    2. ``icc = (MSR - MSE) / (MSR + (k-1) MSE + k (MSC - MSE) / n)``;
    3. F test of ICC = 0: ``F = MSR / MSE`` on ``n-1`` and ``(n-1)(k-1)`` df;
    4. Satterthwaite-style df of McGraw & Wong, with ``a = k icc``,
       ``b = n (1 + (k-1) icc) - k icc`` (their a, b times ``n (1 - icc)``)::

           v = (a MSC + b MSE)^2 / ((a MSC)^2 / (k-1) + (b MSE)^2 / ((n-1)(k-1)))

    5. with ``F* = F_(1-alpha/2)(n-1, v)`` and ``F** = F_(1-alpha/2)(v, n-1)``::

           low  = n (MSR - F* MSE) / (F* (k MSC + (kn - k - n) MSE) + n MSR)
           high = n (F** MSR - MSE) / (k MSC + (kn - k - n) MSE + n F** MSR)

    This is the interval of SPSS and of ``pingouin.intraclass_corr`` (row ``ICC(A,1)``).
    Raises ``ValueError`` on NaNs, fewer than 2 subjects or raters, or constant data.
    """
    alpha = _alpha(confidence)
    a = _ratings(data)
    n, k = a.shape
    # 1. mean squares
    msr, msc, mse, _ = _mean_squares(a)
    # 2. point estimate; the denominator MSR + (k-1) MSE + k (MSC - MSE)/n is written with
    #    integer coefficients so that it is exactly 0 when it should be (all terms >= 0)
    denom = msr + k * msc / n + mse * ((n - 1) * (k - 1) - 1) / n
    if msr == 0.0 and mse == 0.0:
        raise _undefined("residual")
    if denom == 0.0:  # MSR = MSC = 0 with 2 subjects x 2 raters
        raise ValueError(
            "the 2 subjects and the 2 raters all have the same mean: "
            "ICC(A,1) is undefined (division by zero)."
        )
    icc = (msr - mse) / denom
    # 3. F test
    df1, df2 = n - 1, (n - 1) * (k - 1)
    f_value = np.inf if mse == 0.0 else msr / mse
    p_value = _f_test(f_value, df1, df2)
    if msc == 0.0 and mse == 0.0:  # every rater gives every subject the same score
        return ICCResult(1.0, 1.0, 1.0, float(f_value), df1, df2, p_value, n, k)
    # 4. approximate denominator df v
    ca = k * icc
    cb = n * (1.0 + (k - 1) * icc) - k * icc
    v_den = (ca * msc) ** 2 / (k - 1) + (cb * mse) ** 2 / df2
    if v_den == 0.0:  # only for pathological tables: no subject or rater effect at all
        raise ValueError(
            "the subjects and the raters do not differ at all (only residual noise): "
            "the ICC(A,1) confidence interval is undefined."
        )
    v = (ca * msc + cb * mse) ** 2 / v_den
    # 5. confidence bounds
    f_star = _st.f.ppf(1.0 - alpha / 2.0, df1, v)
    f_2star = _st.f.ppf(1.0 - alpha / 2.0, v, df1)
    c = k * msc + (k * n - k - n) * mse
    low = n * (msr - f_star * mse) / (f_star * c + n * msr)
    high = n * (f_2star * msr - mse) / (c + n * f_2star * msr)
    return ICCResult(float(icc), float(low), float(high), float(f_value), df1, df2, p_value, n, k)


def icc_c1(data, confidence: float = 0.95) -> ICCResult:
    """ICC(C,1): two-way model, consistency, single rater (dimensionless).

    ICC(C,1) of McGraw & Wong (1996) = ICC(3,1) of Shrout & Fleiss (1979): rater offsets
    are removed, so it measures whether systems rank and space subjects alike.
    ``icc = (MSR - MSE) / (MSR + (k-1) MSE)``, ``F = MSR / MSE`` on ``n-1`` and
    ``(n-1)(k-1)`` df, CI from the F distribution (see :func:`icc_1`).
    Raises ``ValueError`` on NaNs, fewer than 2 subjects or raters, or when subjects do
    not differ and there is no residual (0/0).
    """
    alpha = _alpha(confidence)
    a = _ratings(data)
    n, k = a.shape
    msr, _, mse, _ = _mean_squares(a)
    if msr == 0.0 and mse == 0.0:
        raise _undefined("residual")
    icc = (msr - mse) / (msr + (k - 1) * mse)
    df1, df2 = n - 1, (n - 1) * (k - 1)
    f_value = np.inf if mse == 0.0 else msr / mse
    low, high = _f_ratio_ci(f_value, df1, df2, k, alpha)
    return ICCResult(
        float(icc), low, high, float(f_value), df1, df2, _f_test(f_value, df1, df2), n, k
    )


def icc_1(data, confidence: float = 0.95) -> ICCResult:
    """ICC(1,1): one-way random effects, single rater (dimensionless).

    ICC(1,1) of Shrout & Fleiss (1979) = ICC(1) of McGraw & Wong (1996); raters are not
    identified, rater and residual variance are pooled into MSW.

    1. ``MSW = (SS_raters + SS_error) / (n (k-1))``;
    2. ``icc = (MSR - MSW) / (MSR + (k-1) MSW)``;
    3. ``F = MSR / MSW`` on ``n-1`` and ``n(k-1)`` df;
    4. ``F_L = F / F_(1-alpha/2)(n-1, n(k-1))``, ``F_U = F * F_(1-alpha/2)(n(k-1), n-1)``,
       ``low = (F_L - 1) / (F_L + k - 1)``, ``high = (F_U - 1) / (F_U + k - 1)``.

    Raises ``ValueError`` on NaNs, fewer than 2 subjects or raters, or constant data.
    """
    alpha = _alpha(confidence)
    a = _ratings(data)
    n, k = a.shape
    msr, _, _, msw = _mean_squares(a)
    if msr == 0.0 and msw == 0.0:
        raise _undefined("within-subject")
    icc = (msr - msw) / (msr + (k - 1) * msw)
    df1, df2 = n - 1, n * (k - 1)
    f_value = np.inf if msw == 0.0 else msr / msw
    low, high = _f_ratio_ci(f_value, df1, df2, k, alpha)
    return ICCResult(
        float(icc), low, high, float(f_value), df1, df2, _f_test(f_value, df1, df2), n, k
    )
