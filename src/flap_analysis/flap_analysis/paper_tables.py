"""The paper's further analyses and a reviewer's tables, from the fitted sets and their rows.

Per set (:func:`enrich`, into ``SlopeRow.extra`` and so slopes.csv):

* ``a0_se_per_rad`` and ``qsbe_full_se_per_rad``: a0's SE (stats.a0_standard_error) and the band
  it puts on the QSBE prediction (the prediction is a0 times a factor of St).
* ``cm_ac_se_paper``: SE(C_M_AC) the paper's way (stats.cm_ac_se_paper; the regression-based
  ``cm_ac_se`` stays beside it).
* ``cl_slope_per_rad`` (+ SE) and ``cl0``: the lift slope of the set, for the trim relation (eq. 15:
  C_M_AC = x_tilde C_L, so a trimmed flier needs x_tilde = C_M_AC / C_L; stable trim, x_tilde > 0
  with C_L > 0, needs C_M_AC > 0).
* ``sm_slope_per_rad``: the static-margin family (Fig. grand_stability b, findCOMrange.m): about a
  centre of mass at static margin x_tilde = x_AC - x_CoM (chords) the slope is
  -x_tilde dC_N/dalpha, a line through 0 at the AC whose steepness is -dC_N/dalpha.
* ``reynolds``: Re = rho U c / mu (mu of air at 20 C, 1.81e-5 Pa s; Table 1's Re = U c / nu).
* ``stiffness_le_nm_per_rad``: -slope q S c, the dimensional pitch stiffness about the LE;
  ``inertia_qs_min_kgm2``: the pitch inertia above which f / f_n >= 10 (the paper's quasi-static
  criterion, f_n = sqrt(k / I) / 2 pi as calc_nat_freq.m); with ``pitch_inertia_kgm2`` given,
  ``f_over_fn`` itself.
* ``u_rel_sd``, ``rho_rel_sd``: the scatter of U and rho over the set's trials (relative).

Campaign level (:func:`campaign_tables`): the power laws with intervals and tests, the
stabilising St of path (ii), repeatability of the replicate (-v2) sets, the uncertainty budget.
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from flap_common.rig import Rig

from . import stats
from .records import SlopeRow, TrialRow, replicate_of
from .stability import group_sets, linear_fit

MU_AIR_PAS = 1.81e-5
QUASI_STATIC_RATIO = 10.0      # f / f_n above this: quasi-static (the paper's SI, after Taylor 2002)
GAMMA_TY_FULL_SCALE_NM = 5.0   # ATI Gamma SI-65-5 rated Ty (its .cal's UserAxis max)
NAN = math.nan


def _finite(*v) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in v)


def set_members(rows: Sequence[TrialRow]) -> dict[tuple, list[TrialRow]]:
    """{(body_config, body_subtracted, U, f): rows} exactly as the set fits group them."""
    return group_sets(rows)


def _a0_ses(slopes: Sequence[SlopeRow], weighting: str) -> dict[tuple, float]:
    out: dict[tuple, list[float]] = defaultdict(list)
    for s in slopes:
        if s.frequency_hz == 0:
            out[(s.body_config, s.body_subtracted)].append(s.slope_se_per_rad)
    return {k: stats.a0_standard_error(v, weighting) for k, v in out.items()}


def enrich(slopes: Sequence[SlopeRow], rows: Sequence[TrialRow], rig: Rig, *, a0_weighting: str = 'mean',
           pitch_inertia_kgm2: Optional[float] = None) -> None:
    """Fill the per-set extras of the module doc into each SlopeRow's ``extra`` (in place)."""
    members = set_members(rows)
    a0_se = _a0_ses(slopes, a0_weighting)
    for s in slopes:
        ex = s.extra
        se0 = a0_se.get((s.body_config, s.body_subtracted), NAN)
        ex['a0_se_per_rad'] = se0
        factor = s.qsbe_full_per_rad / s.a0_per_rad if _finite(s.a0_per_rad) and s.a0_per_rad else NAN
        ex['qsbe_full_se_per_rad'] = abs(factor) * se0 if _finite(factor, se0) else NAN
        rs = members.get((s.body_config, s.body_subtracted, s.wind_speed_mps, s.frequency_hz), [])
        if not rs:
            continue
        n = [r.n_std or r.n_wingbeats_used for r in rs]
        ex['cm_ac_se_paper'] = stats.cm_ac_se_paper([r.cm_le_std for r in rs], [r.cn_std for r in rs], n,
                                                    s.x_ac_chord)
        cl = linear_fit([r.pitch_rad for r in rs], [r.cl for r in rs])
        ex['cl_slope_per_rad'], ex['cl_slope_se_per_rad'], ex['cl0'] = cl.slope, cl.slope_se, cl.intercept
        cn_slope = float(ex.get('cn_slope_per_rad', NAN))
        ex['sm_slope_per_rad'] = -cn_slope
        u = np.array([r.wind_speed_mps for r in rs], dtype=float)
        rho = np.array([r.air_density_kgpm3 for r in rs], dtype=float)
        um, rhom = float(np.nanmean(u)), float(np.nanmean(rho))
        ex['reynolds'] = rhom * um * rig.chord_m / MU_AIR_PAS if _finite(um, rhom) else NAN
        ex['u_rel_sd'] = float(np.nanstd(u, ddof=1) / um) if u.size > 1 and um > 0 else NAN
        ex['rho_rel_sd'] = float(np.nanstd(rho, ddof=1) / rhom) if rho.size > 1 and rhom > 0 else NAN
        q = 0.5 * rhom * um * um
        k = -s.slope_per_rad * q * rig.wing_area_m2 * rig.chord_m
        ex['stiffness_le_nm_per_rad'] = k
        ex['q_pa'] = q
        f = s.frequency_hz
        if f > 0 and _finite(k) and k > 0:
            ex['inertia_qs_min_kgm2'] = k * (QUASI_STATIC_RATIO / (2 * math.pi * f)) ** 2
            if pitch_inertia_kgm2:
                ex['f_over_fn'] = f / (math.sqrt(k / pitch_inertia_kgm2) / (2 * math.pi))
        else:
            ex['inertia_qs_min_kgm2'] = NAN
        if pitch_inertia_kgm2 and 'f_over_fn' not in ex:
            ex['f_over_fn'] = NAN


# ----- campaign level --------------------------------------------------------------------------
@dataclass
class LawReport:
    key: tuple
    data: stats.PowerLawSummary
    model: Optional[stats.PowerLawSummary]
    comparison: Optional[stats.LawComparison]
    agreement: stats.Agreement
    a0: float
    a0_se: float


@dataclass
class Stabilising:
    """x_AC(St) = x0 + x1 St over the flapping sets, and the St at which a CoM turns stable."""

    key: tuple
    x0: float
    x1: float
    cov: np.ndarray
    points: list = field(default_factory=list)      # [(x_com, St*, SE)]


@dataclass
class Repeat:
    """A replicate set against its first run."""

    body_config: str
    body_subtracted: bool
    wind_speed_mps: float
    frequency_hz: float
    replicate: int
    slope_first: float
    slope_rep: float
    diff: float
    diff_se: float
    z: float
    n_pairs: int
    rms_cm_diff: float          # RMS of C_M_LE(replicate) - C_M_LE(first) over the shared angles
    trial_sd: float             # the scatter of one trial between runs: sd(differences) / sqrt 2
    within_se: float            # the mean within-trial SE (SD across wingbeats / sqrt n)


@dataclass
class Tables:
    laws: list[LawReport] = field(default_factory=list)
    stabilising: list[Stabilising] = field(default_factory=list)
    repeats: list[Repeat] = field(default_factory=list)
    budget: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def law_reports(slopes: Sequence[SlopeRow], fits, level: float = 0.95) -> list[LawReport]:
    out = []
    weighted = bool(getattr(fits, 'weighted', False))
    for key, fit in sorted(getattr(fits, 'data', {}).items()):
        mine = [s for s in slopes if (s.body_config, s.body_subtracted) == key]
        a0s = [s.a0_per_rad for s in mine if _finite(s.a0_per_rad)]
        a0 = a0s[0] if a0s else NAN
        a0_se = next((float(s.extra.get('a0_se_per_rad', NAN)) for s in mine), NAN)
        model_fit = getattr(fits, 'qsbe', {}).get(key)
        flapping = [s for s in mine if s.frequency_hz > 0 and s.strouhal > 0]
        factors = [s.qsbe_full_per_rad / a0 if _finite(a0) and a0 else NAN for s in flapping]
        agreement = stats.model_agreement([s.slope_per_rad for s in flapping],
                                          [s.slope_se_per_rad for s in flapping], factors, a0, a0_se)
        model = None
        comparison = None
        if model_fit is not None:
            model = stats.power_law_summary(model_fit, level)
            rel = a0_se / abs(a0) if _finite(a0, a0_se) and a0 else 0.0
            model = _widen(model, rel)
            comparison = stats.compare_laws(fit, model_fit, a0, a0_se)
        out.append(LawReport(key, stats.power_law_summary(fit, level, weighted), model, comparison,
                             agreement, a0, a0_se))
    return out


def _widen(m: stats.PowerLawSummary, rel: float) -> stats.PowerLawSummary:
    """The model's a and c scale with a0: add a0's relative error to their SEs and intervals."""
    from dataclasses import replace

    def w(p: stats.ParamInterval) -> stats.ParamInterval:
        se = math.sqrt(p.se ** 2 + (p.value * rel) ** 2) if _finite(p.se) else abs(p.value * rel)
        q = m.quantile if _finite(m.quantile) else 1.959963984540054
        return stats.ParamInterval(p.value, se, p.value - q * se, p.value + q * se)
    return replace(m, a=w(m.a), c=w(m.c))


def stabilising(slopes: Sequence[SlopeRow], n_com: int = 3) -> list[Stabilising]:
    """Path (ii) of Fig. grand_stability: the St at which a CoM just aft of the low-St AC turns stable.

    x_AC is fitted linearly in St over each group's flapping sets; a CoM at x_com is stable where
    x_AC(St) > x_com, so it turns stable at St* = (x_com - x0) / x1 (SE by the delta method).
    The CoMs are ``n_com`` points evenly inside the measured x_AC range.
    """
    groups: dict[tuple, list[SlopeRow]] = defaultdict(list)
    for s in slopes:
        if s.frequency_hz > 0 and s.strouhal > 0 and _finite(s.x_ac_chord):
            groups[(s.body_config, s.body_subtracted)].append(s)
    out = []
    for key, ss in sorted(groups.items()):
        if len(ss) < 3:
            continue
        st = np.array([s.strouhal for s in ss])
        x = np.array([s.x_ac_chord for s in ss])
        design = np.column_stack([np.ones_like(st), st])
        coef, *_ = np.linalg.lstsq(design, x, rcond=None)
        resid = x - design @ coef
        s2 = float(resid @ resid) / max(st.size - 2, 1)
        cov = s2 * np.linalg.inv(design.T @ design)
        x0, x1 = float(coef[0]), float(coef[1])
        res = Stabilising(key, x0, x1, cov)
        if x1 != 0:
            lo, hi = x0 + x1 * st.min(), x0 + x1 * st.max()
            for xc in np.linspace(lo, hi, n_com + 2)[1:-1]:
                s_star = (xc - x0) / x1
                grad = np.array([-1.0 / x1, -(xc - x0) / x1 ** 2])
                res.points.append((float(xc), float(s_star), float(math.sqrt(max(grad @ cov @ grad, 0.0)))))
        out.append(res)
    return out


def repeatability(rows: Sequence[TrialRow], slopes: Sequence[SlopeRow]) -> list[Repeat]:
    """Each replicate (-v2) set against the first run's set (the lab's "2 Hz v2", "4 Hz v2")."""
    reps: dict[tuple, list[TrialRow]] = defaultdict(list)
    firsts: dict[tuple, dict[float, TrialRow]] = defaultdict(dict)
    for r in rows:
        if not (r.valid and r.wings_attached and not r.wind_off and _finite(r.cm_le, r.pitch_rad)):
            continue
        u = r.nominal_wind_speed_mps if _finite(r.nominal_wind_speed_mps) else r.wind_speed_mps
        key = (r.body_config, bool(r.body_subtracted), round(float(u), 9), round(float(r.frequency_hz), 9))
        rep = replicate_of(r.trial_id)
        if rep > 1:
            reps[(*key, rep)].append(r)
        else:
            firsts[key][round(r.pitch_rad, 9)] = r
    by_key = {(s.body_config, s.body_subtracted, s.wind_speed_mps, s.frequency_hz): s for s in slopes}
    out = []
    for (cfg, sub, u, f, rep), rs in sorted(reps.items()):
        first = by_key.get((cfg, sub, u, f))
        fit = linear_fit([r.pitch_rad for r in rs], [r.cm_le for r in rs])
        if first is None or not _finite(fit.slope):
            continue
        pairs = [(r, firsts[(cfg, sub, u, f)].get(round(r.pitch_rad, 9))) for r in rs]
        pairs = [(a, b) for a, b in pairs if b is not None]
        d = np.array([a.cm_le - b.cm_le for a, b in pairs])
        within = [x.cm_le_std / math.sqrt(x.n_std or x.n_wingbeats_used)
                  for p in pairs for x in p if _finite(x.cm_le_std) and (x.n_std or x.n_wingbeats_used)]
        diff = fit.slope - first.slope_per_rad
        dse = math.sqrt(fit.slope_se ** 2 + first.slope_se_per_rad ** 2) if _finite(fit.slope_se) else NAN
        out.append(Repeat(cfg, sub, u, f, rep, first.slope_per_rad, fit.slope, diff, dse,
                          diff / dse if _finite(dse) and dse > 0 else NAN, len(pairs),
                          float(np.sqrt(np.mean(d * d))) if d.size else NAN,
                          float(np.std(d, ddof=1) / math.sqrt(2)) if d.size > 1 else NAN,
                          float(np.mean(within)) if within else NAN))
    return out


def budget(slopes: Sequence[SlopeRow], rows: Sequence[TrialRow], rig: Rig, drift: Optional[dict] = None,
           sensor_accuracy_pct_fs: Optional[float] = None,
           ty_full_scale_nm: float = GAMMA_TY_FULL_SCALE_NM) -> list[dict]:
    """Per set, what each source puts on C_M_LE and on the slope (coefficient units).

    * U: q goes with U^2, so a relative U error e scales the coefficients by 2e: 2 u_rel_sd |slope|.
    * rho: the same with rho's scatter (rho_rel_sd |slope|).
    * sensor: an offset of ``sensor_accuracy_pct_fs`` % of Ty's full scale (the certificate's
      accuracy; the .cal carries the full scale, not the accuracy) is ``acc FS / (q S c)`` in C_M;
      without the figure the column gives C_M per 1 % FS.
    * drift: the median |Ty after - Ty before| of the set's trials' drift offsets / (q S c).
    * statistics: the regression SE of the slope and the mean within-trial SE of C_M.
    """
    members = set_members(rows)
    subtracted = {x.body_config for x in slopes if x.body_subtracted}
    out = []
    for s in slopes:
        if not s.body_subtracted and s.body_config in subtracted:
            continue                     # the reading the paper reports: body-subtracted where it exists
        ex = s.extra
        q = float(ex.get('q_pa', NAN))
        qsc = q * rig.wing_area_m2 * rig.chord_m
        rs = members.get((s.body_config, s.body_subtracted, s.wind_speed_mps, s.frequency_hz), [])
        acc = sensor_accuracy_pct_fs if sensor_accuracy_pct_fs is not None else 1.0
        sensor_cm = acc / 100.0 * ty_full_scale_nm / qsc if _finite(qsc) and qsc > 0 else NAN
        drift_cm = NAN
        if drift and rs and _finite(qsc) and qsc > 0:
            d = [abs(rec.after[4] - rec.before[4]) for r in rs for rec in drift.get((r.sweep_id, r.trial_id), [])]
            if d:
                drift_cm = float(np.median(d)) / qsc
        within = [r.cm_le_std / math.sqrt(r.n_std or r.n_wingbeats_used) for r in rs
                  if _finite(r.cm_le_std) and (r.n_std or r.n_wingbeats_used)]
        ur, rr = float(ex.get('u_rel_sd', NAN)), float(ex.get('rho_rel_sd', NAN))
        out.append({'body_config': s.body_config, 'body_subtracted': s.body_subtracted,
                    'wind_speed_mps': s.wind_speed_mps, 'frequency_hz': s.frequency_hz,
                    'q_pa': q, 'u_rel_sd': ur, 'rho_rel_sd': rr,
                    'slope_from_u_per_deg': 2 * ur * abs(s.slope_per_rad) * math.pi / 180,
                    'slope_from_rho_per_deg': rr * abs(s.slope_per_rad) * math.pi / 180,
                    'cm_sensor': sensor_cm,
                    'sensor_basis': (f'{acc:g} % FS of Ty = {ty_full_scale_nm:g} N m'
                                     + ('' if sensor_accuracy_pct_fs is not None else ' (per 1 % FS)')),
                    'cm_drift': drift_cm, 'cm_within_se': float(np.mean(within)) if within else NAN,
                    'slope_se_per_deg': s.slope_se_per_rad * math.pi / 180})
    return out


def campaign_tables(slopes: Sequence[SlopeRow], fits, rows: Sequence[TrialRow], rig: Rig, *,
                    drift: Optional[dict] = None, sensor_accuracy_pct_fs: Optional[float] = None,
                    pitch_inertia_kgm2: Optional[float] = None) -> Tables:
    t = Tables(law_reports(slopes, fits), stabilising(slopes), repeatability(rows, slopes),
               budget(slopes, rows, rig, drift, sensor_accuracy_pct_fs))
    for s in slopes:
        r = s.extra.get('f_over_fn')
        if pitch_inertia_kgm2 and _finite(r) and r < QUASI_STATIC_RATIO:
            t.warnings.append(f'quasi-static assumption doubtful for {s.body_config} U={s.wind_speed_mps:g} m/s '
                              f'f={s.frequency_hz:g} Hz: f / f_n = {r:.2f} < {QUASI_STATIC_RATIO:g} '
                              f'(I = {pitch_inertia_kgm2:g} kg m^2, CoM at the LE)')
    return t
