"""Stability slopes from cycle-averaged trials: regression, a0, QSBE predictions, aerodynamic centre.

Sets are (body_config, body_subtracted, nominal U, f). Only valid wings-attached rows enter a set
(body-only replicates are for the subtraction, done before this). Nominal U is the trial spec's
``nominal_wind_speed_mps``; when that is NaN the measured U is clustered (gap > tolerance starts a
new set) within each (body_config, body_subtracted, f) and the set's U is the cluster mean.

a0 is taken from the gliding (f = 0) sets of the same body_config and body_subtracted, *pooled*
by default (the paper finds a0 independent of Re, Fig. S3): the plain mean of their slopes, as the
lab's scripts take it (``a0_weighting='mean'``), or the inverse-variance weighted mean
(``a0_weighting='weighted'``). ``a0_mode='per_u'`` uses the gliding set at the same nominal U
(pooled if missing).

The reduced model's Strouhal convention (``reduced_convention``): ``'small_angle'`` evaluates the model with the small-angle St_sa = St theta_m / sin theta_m from Table 1's St, which
reproduces the paper's 11-63 % gains; ``'as_plotted'`` uses the paper's printed 0.93 + 3.95 St^2
with Table 1's St directly (its Fig. stability_slopes curve; the default, PAPER_REDUCED_CONVENTION).

Aerodynamic centre: the moment about a point x chords aft of the LE is cm' = cm_le + cn x
(M' = M + N x, eq. 13). Least squares is linear in the data, so the regression slope of cm' is
exactly slope(cm_le) + x slope(cn) and the AC is x_ac = -slope(cm_le)/slope(cn) in closed form
(the paper's iterative search converges to the same point; it adds nothing). The error measure is
the paper's: how far x must move from the AC for the slope to equal the SE of the slope at the AC,
|SE_ac / slope(cn)|. C_M_AC is the mean of cm' at x_ac over the set's trials; its SE combines the
scatter about that mean (SE of the mean) and the x_ac error propagated through eq. 13
(mean(cn) * x_err), in quadrature.

The effective-wind re-normalisation multiplies the slope by (U / u_eff)^2 with the paper's mean
effective wind: its closed form (eq. 12) is the RMS over span and cycle (``effective_wind='rms'``,
the default); ``'mean'`` uses the true mean <|u_eff|> (by quadrature, slightly lower).
"""
from __future__ import annotations

import math
import warnings
from collections import defaultdict
from dataclasses import dataclass, replace
from typing import Iterable, Literal, Optional, Sequence

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit

from flap_analysis import qsbe
from flap_analysis.records import SlopeRow, TrialRow, replicate_of
from flap_common.coefficients import dynamic_pressure
from flap_common.rig import Rig


# What flap-analyze and the live campaign use by default: what the paper printed (its dashed
# line; the grey points divided by mean(u_rel) as the lab's scripts do). One place, so live and
# offline results are the same numbers.
PAPER_REDUCED_CONVENTION = 'as_plotted'
PAPER_EFFECTIVE_WIND = 'mean'

NAN = math.nan


@dataclass(frozen=True)
class LinearFit:
    """y = slope x + intercept by least squares; SEs NaN when n < 3 (no residual dof)."""

    slope: float
    intercept: float
    slope_se: float
    intercept_se: float
    residual_var: float
    n: int


def linear_fit(x: Sequence[float], y: Sequence[float]) -> LinearFit:
    """Ordinary least squares with the usual standard errors (residual variance on n - 2 dof)."""
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    n = xa.size
    if n != ya.size:
        raise ValueError('linear_fit: x and y differ in length')
    if n < 2 or np.ptp(xa) == 0:
        return LinearFit(NAN, NAN, NAN, NAN, NAN, n)
    xm, ym = xa.mean(), ya.mean()
    dx = xa - xm
    sxx = float(dx @ dx)
    slope = float(dx @ (ya - ym)) / sxx
    intercept = float(ym - slope * xm)
    if n < 3:
        return LinearFit(slope, intercept, NAN, NAN, NAN, n)
    resid = ya - (intercept + slope * xa)
    s2 = float(resid @ resid) / (n - 2)
    return LinearFit(slope, intercept, math.sqrt(s2 / sxx), math.sqrt(s2 * (1.0 / n + xm * xm / sxx)), s2, n)


@dataclass(frozen=True)
class AeroCentre:
    x_chord: float      # aft of the LE, chords
    x_err_chord: float  # paper's error measure
    cm_ac: float
    cm_ac_se: float
    cn_slope: float


def aerodynamic_centre(alpha: Sequence[float], cm_le: Sequence[float], cn: Sequence[float]) -> AeroCentre:
    """Point (chords aft of the LE) where d cm'/d alpha = 0, cm' = cm_le + cn x; see module doc."""
    a, m, nn = (np.asarray(v, dtype=float) for v in (alpha, cm_le, cn))
    fm, fn = linear_fit(a, m), linear_fit(a, nn)
    if not (math.isfinite(fm.slope) and math.isfinite(fn.slope)) or fn.slope == 0:
        return AeroCentre(NAN, NAN, NAN, NAN, fn.slope)
    x = -fm.slope / fn.slope
    shifted = m + nn * x
    fa = linear_fit(a, shifted)
    x_err = abs(fa.slope_se / fn.slope) if math.isfinite(fa.slope_se) else NAN
    cm_ac = float(shifted.mean())
    if math.isfinite(fa.residual_var):
        cm_ac_se = math.sqrt(fa.residual_var / a.size + (float(nn.mean()) * x_err) ** 2)
    else:
        cm_ac_se = NAN
    return AeroCentre(x, x_err, cm_ac, cm_ac_se, fn.slope)


def _finite(*values: float) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def _usable(rows: Iterable[TrialRow]) -> list[TrialRow]:
    """Valid wings-on rows with finite numbers, first runs only (a -v2 replicate is not pooled
    into its set: the lab analyses "2 Hz v2" apart; repeatability.py compares it)."""
    return [r for r in rows if r.valid and r.wings_attached and replicate_of(r.trial_id) == 1
            and _finite(r.cm_le, r.cn, r.pitch_rad, r.frequency_hz, r.wind_speed_mps)]


def _cluster(values: list[float], tolerance: float) -> list[int]:
    """Label sorted-gap clusters of ``values`` (a gap > tolerance starts a new cluster)."""
    order = sorted(range(len(values)), key=lambda i: values[i])
    labels = [0] * len(values)
    label, last = 0, None
    for i in order:
        if last is not None and values[i] - last > tolerance:
            label += 1
        labels[i] = label
        last = values[i]
    return labels


def group_sets(rows: Iterable[TrialRow], wind_tolerance_mps: float = 0.25) -> dict[tuple, list[TrialRow]]:
    """{(body_config, body_subtracted, nominal U, f): rows}; see the module doc for nominal U."""
    by_cf: dict[tuple, list[TrialRow]] = defaultdict(list)
    for r in _usable(rows):
        by_cf[(r.body_config, bool(r.body_subtracted), round(float(r.frequency_hz), 9))].append(r)
    sets: dict[tuple, list[TrialRow]] = {}
    for (config, sub, f), members in by_cf.items():
        nominal = [r for r in members if _finite(r.nominal_wind_speed_mps)]
        for r in nominal:
            sets.setdefault((config, sub, round(float(r.nominal_wind_speed_mps), 9), f), []).append(r)
        measured = [r for r in members if not _finite(r.nominal_wind_speed_mps)]
        labels = _cluster([r.wind_speed_mps for r in measured], wind_tolerance_mps)
        clusters: dict[int, list[TrialRow]] = defaultdict(list)
        for r, lab in zip(measured, labels):
            clusters[lab].append(r)
        for members_u in clusters.values():
            u = round(float(np.mean([r.wind_speed_mps for r in members_u])), 9)
            sets.setdefault((config, sub, u, f), []).extend(members_u)
    return dict(sorted(sets.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2], kv[0][3])))


def _weighted_mean(slopes: list[float], ses: list[float], weighted: bool = True) -> float:
    if not slopes:
        return NAN
    if weighted and all(_finite(s) and s > 0 for s in ses):
        w = np.array([1.0 / (s * s) for s in ses])
        return float(np.dot(w, slopes) / w.sum())
    return float(np.mean(slopes))


def _a0_table(gliding: dict[tuple, LinearFit], mode: str, u_tolerance: float, weighted: bool = False):
    """a0(config, sub, U) from the gliding fits: pooled (plain or weighted mean) or per U."""
    pooled: dict[tuple, float] = {}
    grouped: dict[tuple, list[tuple[float, LinearFit]]] = defaultdict(list)
    for (config, sub, u), fit in gliding.items():
        if math.isfinite(fit.slope):
            grouped[(config, sub)].append((u, fit))
    for key, fits in grouped.items():
        pooled[key] = _weighted_mean([f.slope for _, f in fits], [f.slope_se for _, f in fits], weighted)

    def lookup(config: str, sub: bool, u: float) -> float:
        if mode == 'per_u':
            near = [f for uu, f in grouped.get((config, sub), []) if abs(uu - u) <= u_tolerance]
            if near:
                return near[0].slope
        return pooled.get((config, sub), NAN)
    return lookup


@dataclass(frozen=True)
class SetFit:
    """The part of one set's fit that does not depend on a0 (``fit_sets`` step 1).

    A set's slope, SEs, St, aerodynamic centre and effective wind come from its own rows; a0 only
    scales the QSBE predictions (``full_factor``, ``reduced_factor``) and enters the deviation.
    So a moved a0 is applied to a cached SetFit by :func:`slope_row` in O(1), with the very
    arithmetic a full refit does (bit-identical).
    """

    key: tuple                 # (body_config, body_subtracted, U, f) as group_sets gives it
    fit: LinearFit
    strouhal: float
    full_factor: float         # NaN when St is unusable
    reduced_factor: float
    eff2: float
    ac: AeroCentre
    n_angles: int
    trial_ids: tuple[str, ...]
    reduced_convention: str
    effective_wind: str


def with_chain_error(fit: LinearFit, members: list[TrialRow], rig: Rig) -> LinearFit:
    """``fit`` with the drift chain's random walk added to its slope SE when every member was
    corrected along a chain (flap-analyze --drift-chain; drift_chain.chain_slope_variance)."""
    if not members or not _finite(fit.slope_se) or any(
            r.drift_chain_step < 0 or not _finite(r.drift_chain_var_nm2) for r in members):
        return fit
    from .drift_chain import chain_slope_variance
    qsc = [dynamic_pressure(r.air_density_kgpm3, r.wind_speed_mps) * rig.wing_area_m2 * rig.chord_m for r in members]
    extra = chain_slope_variance([r.pitch_rad for r in members], [r.drift_chain_step for r in members],
                                 [r.drift_chain_var_nm2 for r in members], qsc,
                                 chains=[r.sweep_id for r in members])
    if not _finite(extra):
        return fit
    return replace(fit, slope_se=math.sqrt(fit.slope_se ** 2 + extra))


def fit_set(key: tuple, members: list[TrialRow], rig: Rig, *,
            reduced_convention: Literal['small_angle', 'as_plotted'] = PAPER_REDUCED_CONVENTION,
            effective_wind: Literal['rms', 'mean'] = PAPER_EFFECTIVE_WIND) -> SetFit:
    """Step 1 of ``fit_sets`` for one set of ``group_sets``: everything but a0."""
    _config, _sub, u, f = key
    fit = with_chain_error(linear_fit([r.pitch_rad for r in members], [r.cm_le for r in members]),
                           members, rig)
    st_values = [r.strouhal for r in members if _finite(r.strouhal)]
    st = 0.0 if f == 0 else (float(np.mean(st_values)) if st_values else rig.strouhal(f, u))
    have_st = _finite(st) and st >= 0
    full = qsbe.slope_factor_full(st, rig.amplitude_rad, rig.span_ratio) if have_st else NAN
    reduced = qsbe.slope_factor_reduced(st, rig.amplitude_rad, rig.span_ratio,
                                        convention=reduced_convention) if have_st else NAN
    eff2 = qsbe.mean_effective_wind_ratio(st, rig.amplitude_rad, rig.span_ratio,
                                          kind=effective_wind) ** 2 if have_st else NAN
    ac = aerodynamic_centre([r.pitch_rad for r in members], [r.cm_le for r in members],
                            [r.cn for r in members])
    return SetFit(key, fit, st, full, reduced, eff2, ac, len({round(r.pitch_rad, 9) for r in members}),
                  tuple(r.trial_id for r in members), reduced_convention, effective_wind)


def a0_lookup(set_fits: Iterable[SetFit], a0_mode: Literal['pooled', 'per_u'] = 'pooled',
              wind_tolerance_mps: float = 0.25, a0_weighting: Literal['mean', 'weighted'] = 'mean'):
    """a0(config, sub, U) from the gliding (f = 0) SetFits among ``set_fits`` (in their order;
    ``fit_sets`` passes them sorted by set, so the pooled mean adds in the same order)."""
    gliding = {(c, s, u): sf.fit for sf in set_fits for (c, s, u, f) in (sf.key,) if f == 0}
    return _a0_table(gliding, a0_mode, wind_tolerance_mps, a0_weighting == 'weighted')


def slope_row(sf: SetFit, a0: float, se_target: Optional[float] = None, *, a0_mode: str = 'pooled',
              a0_weighting: str = 'mean') -> SlopeRow:
    """Step 2 of ``fit_sets``: the SlopeRow of a SetFit for a given a0 (O(1))."""
    config, sub, u, f = sf.key
    fit, ac, eff2 = sf.fit, sf.ac, sf.eff2
    have_st = _finite(sf.strouhal) and sf.strouhal >= 0
    full = a0 * sf.full_factor if have_st else NAN
    reduced = a0 * sf.reduced_factor if have_st else NAN
    deviation = (fit.slope - full) / fit.slope_se if _finite(fit.slope_se) and fit.slope_se > 0 else NAN
    met = bool(se_target is not None and _finite(fit.slope_se) and fit.slope_se <= se_target)
    return SlopeRow(
        body_config=config, wind_speed_mps=u, frequency_hz=f, strouhal=sf.strouhal,
        n_angles=sf.n_angles,
        slope_per_rad=fit.slope, slope_se_per_rad=fit.slope_se, intercept=fit.intercept,
        body_subtracted=sub, qsbe_full_per_rad=full, qsbe_reduced_per_rad=reduced,
        x_ac_chord=ac.x_chord, x_ac_err_chord=ac.x_err_chord, cm_ac=ac.cm_ac, cm_ac_se=ac.cm_ac_se,
        slope_eff_per_rad=fit.slope / eff2, slope_eff_se_per_rad=fit.slope_se / eff2,
        a0_per_rad=a0, deviation_se=deviation, se_target_met=met,
        extra={'n_trials': len(sf.trial_ids), 'cn_slope_per_rad': ac.cn_slope,
               'trial_ids': list(sf.trial_ids), 'a0_mode': a0_mode,
               'a0_weighting': a0_weighting, 'reduced_convention': sf.reduced_convention,
               'effective_wind': sf.effective_wind})


def check_options(se_target: Optional[float] = None, a0_mode: str = 'pooled', a0_weighting: str = 'mean',
                  effective_wind: str = PAPER_EFFECTIVE_WIND) -> None:
    """The argument checks of ``fit_sets`` (ValueError naming the bad one)."""
    if a0_mode not in ('pooled', 'per_u'):
        raise ValueError("fit_sets: a0_mode must be 'pooled' or 'per_u'")
    if a0_weighting not in ('mean', 'weighted'):
        raise ValueError("fit_sets: a0_weighting must be 'mean' or 'weighted'")
    if effective_wind not in ('rms', 'mean'):
        raise ValueError("fit_sets: effective_wind must be 'rms' or 'mean'")
    if se_target is not None and not (math.isfinite(se_target) and se_target > 0):
        raise ValueError(f'fit_sets: se_target must be a positive number per radian, got {se_target!r}')


def fit_sets(rows: list[TrialRow], rig: Rig, se_target: Optional[float] = None, *,
             a0_mode: Literal['pooled', 'per_u'] = 'pooled',
             wind_tolerance_mps: float = 0.25,
             a0_weighting: Literal['mean', 'weighted'] = 'mean',
             reduced_convention: Literal['small_angle', 'as_plotted'] = PAPER_REDUCED_CONVENTION,
             effective_wind: Literal['rms', 'mean'] = PAPER_EFFECTIVE_WIND) -> list[SlopeRow]:
    """One SlopeRow per (body_config, body_subtracted, nominal U, f) set of valid wings-on rows.

    ``se_target`` (per radian) sets ``se_target_met`` when the slope SE is at or below it (needs
    >= 3 angles). Sets with fewer than 2 distinct angles get NaN slopes. Sorted by config,
    body_subtracted, U, f. Two steps: :func:`fit_set` per set (a0-free), then :func:`slope_row`
    with the a0 of :func:`a0_lookup`; the live campaign caches step 1.
    """
    check_options(se_target, a0_mode, a0_weighting, effective_wind)
    sets = group_sets(rows, wind_tolerance_mps)
    fits = [fit_set(key, members, rig, reduced_convention=reduced_convention, effective_wind=effective_wind)
            for key, members in sets.items()]
    a0_of = a0_lookup(fits, a0_mode, wind_tolerance_mps, a0_weighting)
    return [slope_row(sf, a0_of(sf.key[0], sf.key[1], sf.key[2]), se_target,
                      a0_mode=a0_mode, a0_weighting=a0_weighting) for sf in fits]


@dataclass(frozen=True)
class PowerLawFit:
    """slope = a St^b + c; ``cov`` is the 3x3 covariance of (a, b, c)."""

    a: float
    b: float
    c: float
    cov: np.ndarray
    n: int = 0
    rms_residual: float = NAN

    @property
    def b_at_bound(self) -> bool:
        """True when the exponent sits on its bound: the data do not determine b."""
        return bool(np.isclose(self.b, B_MIN, rtol=1e-3) or np.isclose(self.b, B_MAX, rtol=1e-3))

    def __call__(self, strouhal):
        return self.a * np.power(np.asarray(strouhal, dtype=float), self.b) + self.c

    @property
    def se(self) -> tuple[float, float, float]:
        d = np.sqrt(np.clip(np.diag(self.cov), 0, None))
        return float(d[0]), float(d[1]), float(d[2])


def _power(st, a, b, c):
    return a * np.power(st, b) + c


B_MIN, B_MAX = 0.5, 4.0   # bounds of the power-law exponent b


def power_law_fit(strouhal: Sequence[float], slope: Sequence[float],
                  sigma: Optional[Sequence[float]] = None) -> PowerLawFit:
    """Fit slope = a St^b + c over the flapping points (St > 0; St = 0 points are ignored).

    ``sigma`` (e.g. the slope SEs) weights the points and makes ``cov`` absolute. Needs >= 4
    flapping points. b is bounded to [0.5, 4] (the reduced model's St^2 and the paper's 1.66 and
    1.77 lie well inside): with few points an unbounded b runs to a degenerate near-logarithm
    whose constant c is meaningless. The start is the best linear fit over a few b.
    """
    st, y = np.asarray(strouhal, dtype=float), np.asarray(slope, dtype=float)
    if st.shape != y.shape:
        raise ValueError('power_law_fit: strouhal and slope differ in length')
    sg = None if sigma is None else np.asarray(sigma, dtype=float)
    if sg is not None and sg.shape != st.shape:
        raise ValueError('power_law_fit: sigma differs in length from strouhal')
    keep = np.isfinite(st) & np.isfinite(y) & (st > 0)
    if sg is not None:
        keep &= np.isfinite(sg) & (sg > 0)
    st, y = st[keep], y[keep]
    sg = None if sg is None else sg[keep]
    if st.size < 4:
        raise ValueError(f'power_law_fit: need at least 4 flapping points (St > 0, finite) to fit '
                         f'a St^b + c, got {st.size}; measure more frequencies or skip the fit')
    w = np.ones_like(st) if sg is None else 1.0 / sg
    best = None
    for b0 in (0.5, 1.0, 1.5, 2.0, 3.0):
        design = np.column_stack([st ** b0, np.ones_like(st)]) * w[:, None]
        coef, *_ = np.linalg.lstsq(design, y * w, rcond=None)
        cost = float(np.sum((design @ coef - y * w) ** 2))
        if best is None or cost < best[0]:
            best = (cost, float(coef[0]), b0, float(coef[1]))
    _, a0, b0, c0 = best
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', OptimizeWarning)
        params, cov = curve_fit(_power, st, y, p0=(a0, b0, c0), sigma=sg, absolute_sigma=sg is not None,
                                bounds=([-np.inf, B_MIN, -np.inf], [np.inf, B_MAX, np.inf]), max_nfev=10000)
    resid = y - _power(st, *params)
    return PowerLawFit(float(params[0]), float(params[1]), float(params[2]), np.asarray(cov),
                       int(st.size), float(np.sqrt(np.mean(resid ** 2))))
