"""The statistics a reviewer asks of the paper's fits: intervals, tests, propagated errors.

* :func:`power_law_summary`: a, b, c of ``slope = a St^b + c`` with standard errors and
  confidence intervals (Student t on n - 3 degrees of freedom when the fit is unweighted, its
  covariance scaled by the residual variance, as MATLAB's ``confint`` of a ``power2`` fit; the
  normal quantile when weighted by the slopes' own SEs, whose covariance is absolute), and the
  test of b = 2 (the reduced model's exponent).
* :func:`compare_laws`: the data's law against the model's, parameter by parameter. The model's
  law is fitted to a0 times a fixed function of St, so its a and c scale with a0 and carry a0's
  error; b does not depend on a0.
* :func:`model_agreement`: chi-square of the measured slopes against the full QSBE prediction
  at each set, with the slopes' SEs and a0's error, which is common to every prediction (so the
  covariance is diag(SE^2) + SE(a0)^2 f f^T, not diagonal).
* :func:`a0_standard_error`: SE of a0 from the gliding sets' regression SEs, for the plain mean
  (sqrt(sum SE_i^2) / n) or the inverse-variance weighted mean (1 / sqrt(sum 1/SE_i^2)).
* :func:`cm_ac_se_paper`: SE(C_M_AC) the paper's way (Fig. moment_NP): each trial's SE from its
  wingbeat-to-wingbeat SDs (SD / sqrt(n wingbeats)) of C_M_LE and C_N, carried through eq. 13
  (M' = M + N x) at the AC, then through the mean over the set's trials.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats as _st

NAN = math.nan


def _finite(*values) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


@dataclass(frozen=True)
class ParamInterval:
    value: float
    se: float
    lo: float
    hi: float


@dataclass(frozen=True)
class PowerLawSummary:
    """a, b, c with SEs and ``level`` intervals; the b = 2 test (t and two-sided p)."""

    a: ParamInterval
    b: ParamInterval
    c: ParamInterval
    n: int
    dof: int
    level: float
    quantile: float
    distribution: str          # 't(n-3)' (unweighted) or 'normal' (SE-weighted, absolute)
    b2_t: float
    b2_p: float
    b_at_bound: bool


def power_law_summary(fit, level: float = 0.95, weighted: bool = False) -> PowerLawSummary:
    """Intervals and the b = 2 test of a ``stability.PowerLawFit``; see the module doc."""
    if not 0 < level < 1:
        raise ValueError(f'power_law_summary: level must be in (0, 1), got {level!r}')
    dof = max(int(fit.n) - 3, 0)
    if weighted:
        q, dist = float(_st.norm.ppf(0.5 + level / 2)), 'normal'
    elif dof > 0:
        q, dist = float(_st.t.ppf(0.5 + level / 2, dof)), f't({dof})'
    else:
        q, dist = NAN, 't(0)'
    se = fit.se

    def iv(v: float, s: float) -> ParamInterval:
        ok = _finite(v, s, q)
        return ParamInterval(v, s, v - q * s if ok else NAN, v + q * s if ok else NAN)
    sb = se[1]
    if _finite(sb) and sb > 0:
        t = (fit.b - 2.0) / sb
        p = float(2 * _st.norm.sf(abs(t))) if weighted else (float(2 * _st.t.sf(abs(t), dof)) if dof else NAN)
    else:
        t, p = NAN, NAN
    return PowerLawSummary(iv(fit.a, se[0]), iv(fit.b, se[1]), iv(fit.c, se[2]), int(fit.n), dof, level,
                           q, dist, float(t), p, bool(fit.b_at_bound))


@dataclass(frozen=True)
class LawComparison:
    """Data minus model per parameter: differences, combined SEs, z and two-sided p."""

    diff: tuple[float, float, float]
    se: tuple[float, float, float]
    z: tuple[float, float, float]
    p: tuple[float, float, float]


def compare_laws(data_fit, model_fit, a0: float, a0_se: float) -> LawComparison:
    """(a, b, c) of the data's law against the model's; the model's a and c carry a0's error."""
    sd = data_fit.se
    rel = (a0_se / abs(a0)) if _finite(a0, a0_se) and a0 != 0 else 0.0
    sm = (abs(model_fit.a) * rel, 0.0, abs(model_fit.c) * rel)
    diff = (data_fit.a - model_fit.a, data_fit.b - model_fit.b, data_fit.c - model_fit.c)
    se = tuple(math.sqrt(x * x + y * y) for x, y in zip(sd, sm))
    z = tuple(d / s if s > 0 else NAN for d, s in zip(diff, se))
    p = tuple(float(2 * _st.norm.sf(abs(v))) if math.isfinite(v) else NAN for v in z)
    return LawComparison(diff, se, z, p)


@dataclass(frozen=True)
class Agreement:
    chi2: float
    dof: int
    p: float


def model_agreement(slopes: Sequence[float], ses: Sequence[float], factors: Sequence[float],
                    a0: float, a0_se: float = 0.0) -> Agreement:
    """Chi-square of slopes against a0 * factor (the full QSBE), a0's error common to all."""
    y, s, f = (np.asarray(v, dtype=float) for v in (slopes, ses, factors))
    keep = np.isfinite(y) & np.isfinite(s) & (s > 0) & np.isfinite(f)
    y, s, f = y[keep], s[keep], f[keep]
    if y.size == 0 or not math.isfinite(a0):
        return Agreement(NAN, 0, NAN)
    r = y - a0 * f
    var_a0 = a0_se * a0_se if math.isfinite(a0_se) else 0.0
    cov = np.diag(s * s) + var_a0 * np.outer(f, f)
    chi2 = float(r @ np.linalg.solve(cov, r))
    return Agreement(chi2, int(y.size), float(_st.chi2.sf(chi2, y.size)))


def a0_standard_error(ses: Sequence[float], weighting: str = 'mean') -> float:
    """SE of a0 from the gliding sets' slope SEs (plain or inverse-variance weighted mean)."""
    s = np.asarray([x for x in ses if _finite(x) and x > 0], dtype=float)
    if s.size == 0 or s.size != len(ses):
        return NAN
    if weighting == 'weighted':
        return float(1.0 / math.sqrt(float(np.sum(1.0 / (s * s)))))
    return float(math.sqrt(float(np.sum(s * s))) / s.size)


def cm_ac_se_paper(cm_std: Sequence[float], cn_std: Sequence[float], n: Sequence[int],
                   x_ac: float) -> float:
    """SE(C_M_AC) from per-trial SDs across wingbeats through eq. 13 (see the module doc).

    NaN when any trial lacks its SDs or its count (e.g. rows reduced before cn_std was kept).
    """
    m, c, k = (np.asarray(v, dtype=float) for v in (cm_std, cn_std, n))
    if m.size == 0 or not math.isfinite(x_ac) or not (np.all(np.isfinite(m)) and np.all(np.isfinite(c))
                                                       and np.all(k >= 1)):
        return NAN
    per_trial_var = (m * m + (x_ac * x_ac) * c * c) / k
    return float(math.sqrt(float(per_trial_var.sum())) / m.size)


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """(mean, half-width, sd) of a small sample (Student t)."""
    v = np.asarray([x for x in values if _finite(x)], dtype=float)
    if v.size < 2:
        return (float(v.mean()) if v.size else NAN, NAN, NAN)
    sd = float(np.std(v, ddof=1))
    return float(v.mean()), float(_st.t.ppf(0.5 + level / 2, v.size - 1) * sd / math.sqrt(v.size)), sd
