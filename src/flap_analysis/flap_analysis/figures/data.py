"""Figures from a campaign's data (flap-analyze), each named after the paper's figure it mirrors.

Every function returns the written path or raises ``Skip`` with the reason it cannot be drawn
from these data (summary.md lists both).
"""
from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from flap_common.rig import Rig

from .. import qsbe
from ..records import SlopeRow, TrialRow
from ._common import MARKERS, PER_DEG, SLOPE_LABEL, ST_LABEL, finish, nominal_u, plt, shade_bio_band


class Skip(Exception):
    """This figure cannot be drawn from these data (the message says why)."""


def cm_ac_se(s: SlopeRow) -> float:
    """SE(C_M_AC) as the paper's Fig. moment_NP draws it (per-wingbeat SDs through eq. 13), the
    regression-based ``cm_ac_se`` where the trials carry no SDs."""
    v = float(s.extra.get('cm_ac_se_paper', math.nan))
    return v if math.isfinite(v) else s.cm_ac_se


def choose_wind_speed(rows: Sequence[TrialRow]) -> Optional[float]:
    """The nominal U with the most distinct frequencies among wings-on rows (ties: nearest the
    paper's 4 m/s, then the lower)."""
    freqs: dict[float, set] = defaultdict(set)
    for r in rows:
        if r.valid and r.wings_attached and not r.wind_off:
            freqs[round(nominal_u(r), 3)].add(round(r.frequency_hz, 3))
    if not freqs:
        return None
    return sorted(freqs, key=lambda u: (-len(freqs[u]), abs(u - 4.0), u))[0]


def preferred(slopes: Sequence[SlopeRow]) -> dict[str, list[SlopeRow]]:
    """{body_config: its sets}, body-subtracted where the config has any, else raw."""
    out: dict[str, list[SlopeRow]] = {}
    for cfg in sorted({s.body_config for s in slopes}):
        mine = [s for s in slopes if s.body_config == cfg]
        sub = [s for s in mine if s.body_subtracted]
        out[cfg] = sorted(sub or mine, key=lambda s: (s.strouhal, s.wind_speed_mps))
    return out


def _reading(ss: Sequence[SlopeRow]) -> str:
    return 'body-subtracted' if ss and ss[0].body_subtracted else 'no body subtraction'


def _u_colours(us: Sequence[float], cmap: str):
    cm = plt.get_cmap(cmap)
    us = sorted(set(us))
    return {u: cm(0.4 + 0.6 * i / max(len(us) - 1, 1)) for i, u in enumerate(us)}


def plot_cm_vs_alpha(path: Path, rows: Sequence[TrialRow], wind_speed: Optional[float] = None) -> Path:
    """Fig. dMda_Hz: cycle-averaged C_M_LE vs alpha for every frequency at one U, +-1 SD."""
    wind_speed = choose_wind_speed(rows) if wind_speed is None else wind_speed
    if wind_speed is None:
        raise Skip('no valid wings-on wind-on trial')
    fig, ax = plt.subplots(figsize=(6, 4.5))
    groups: dict[tuple, list[TrialRow]] = defaultdict(list)
    for r in rows:
        if r.valid and r.wings_attached and not r.wind_off and abs(nominal_u(r) - wind_speed) < 1e-3:
            groups[(r.body_config, r.frequency_hz)].append(r)
    cmap = plt.get_cmap('Reds')
    freqs = sorted({f for _, f in groups})
    for (cfg, f), members in sorted(groups.items()):
        members.sort(key=lambda r: r.pitch_rad)
        a = np.degrees([r.pitch_rad for r in members])
        cm = np.array([r.cm_le for r in members])
        sd = np.array([r.cm_le_std for r in members])
        color = cmap(0.35 + 0.65 * freqs.index(f) / max(len(freqs) - 1, 1))
        ax.errorbar(a, cm, yerr=np.where(np.isfinite(sd), sd, 0), fmt='o', ms=3, color=color,
                    capsize=2, label=f'{cfg}, {f:g} Hz')
        if len(a) >= 2:
            p = np.polyfit(a, cm, 1)
            ax.plot(a, np.polyval(p, a), '-', color=color, lw=1)
    ax.set_xlabel('angle of attack alpha [deg]')
    ax.set_ylabel('cycle-averaged C_M_LE')
    sub = all(r.body_subtracted for m in groups.values() for r in m)
    ax.set_title(f'C_M_LE vs alpha at U = {wind_speed:g} m/s{", body subtracted" if sub else ""}\n'
                 '(bars: +-1 SD across wingbeats; lines: least squares)', fontsize=9)
    return finish(fig, ax, path)


def model_lines(a0: float, rig: Rig, st_max: float, convention: str = 'as_plotted',
                effective_wind: str = 'mean') -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The model curves of Fig. stability_slopes, {name: (St, slope per degree)}: ``full`` and
    ``reduced`` (red axis, scaled by U) and ``full_eff``, ``reduced_eff`` (the grey ones: the same
    predictions rescaled by the effective wind the grey points use, (U / u_eff)^2).

    With ``convention='as_plotted'`` (the default) the reduced line is the paper's dashed
    a0 (0.93 + 3.95 St^2) in Table 1's St, i.e. -0.12 St^2 - 0.028 at a0 = -0.030/deg.
    """
    grid = np.linspace(1e-4, max(st_max * 1.1, 0.05), 160)
    full = a0 * np.asarray(qsbe.slope_factor_full(grid, rig.amplitude_rad, rig.span_ratio)) * PER_DEG
    red = a0 * np.asarray(qsbe.slope_factor_reduced(grid, rig.amplitude_rad, rig.span_ratio,
                                                    convention=convention)) * PER_DEG
    eff2 = np.asarray(qsbe.mean_effective_wind_ratio(grid, rig.amplitude_rad, rig.span_ratio,
                                                     kind=effective_wind)) ** 2
    return {'full': (grid, full), 'reduced': (grid, red), 'full_eff': (grid, full / eff2),
            'reduced_eff': (grid, red / eff2)}


def _model_curves(ax, a0: float, rig: Rig, st_max: float, convention: str, label: str = '',
                  effective_wind: str = 'mean', band: Optional[tuple[float, float]] = None) -> dict:
    """Draw :func:`model_lines` (black: by U; grey: by u_eff) and, given ``band`` = (a0 - SE,
    a0 + SE), the QSBE full curve's band from a0's standard error. Returns the lines' data."""
    lines = model_lines(a0, rig, st_max, convention, effective_wind)
    red_name = ('as plotted, 0.93 + 3.95 St^2' if convention == 'as_plotted'
                else 'small-angle St inside, 0.93 + 4.33 St^2')
    ax.plot(*lines['full'], '-', color='k', lw=1, label=f'{label}QSBE full (eq. 10)')
    ax.plot(*lines['reduced'], '--', color='k', lw=1, label=f'{label}QSBE reduced ({red_name})')
    ax.plot(*lines['full_eff'], '-', color='0.6', lw=1, label=f'{label}QSBE full, by u_eff ({effective_wind})')
    ax.plot(*lines['reduced_eff'], '--', color='0.6', lw=1, label=f'{label}QSBE reduced, by u_eff')
    if band is not None and all(math.isfinite(b) for b in band):
        lo = model_lines(band[0], rig, st_max, convention, effective_wind)['full']
        hi = model_lines(band[1], rig, st_max, convention, effective_wind)['full']
        ax.fill_between(lo[0], lo[1], hi[1], color='k', alpha=0.12, lw=0,
                        label=f'{label}QSBE full, a0 +- 1 SE')
    ax.plot([0], [a0 * PER_DEG], 'k*', ms=8, label=f'{label}a0 (gliding)')
    return lines


def _fit_curve(ax, fit, st: np.ndarray, style: str, color: str, label: str) -> None:
    from ..fits import per_degree
    flapping = st[np.isfinite(st) & (st > 0)]
    if fit is None or flapping.size == 0:
        return
    grid = np.linspace(float(flapping.min()), float(flapping.max()), 120)
    ax.plot(grid, fit(grid) * PER_DEG, style, color=color, lw=1.5, label=f'{label}: {per_degree(fit)}')


def plot_slopes(path: Path, slopes: Sequence[SlopeRow], rig: Rig, fits, options=None) -> Path:
    """Fig. stability_slopes: slope vs St for every (U, f), QSBE full/reduced, both power laws."""
    if not slopes:
        raise Skip('no stability set could be fitted')
    convention = getattr(options, 'reduced_convention', 'as_plotted')
    eff = getattr(options, 'effective_wind', 'mean')
    fig, ax = plt.subplots(figsize=(7, 5.2))
    shade_bio_band(ax)
    titles = []
    for i, (cfg, ss) in enumerate(preferred(slopes).items()):
        m = MARKERS[i % len(MARKERS)]
        reds, greys = _u_colours([s.wind_speed_mps for s in ss], 'Reds'), _u_colours([s.wind_speed_mps for s in ss], 'Greys')
        for u in sorted({s.wind_speed_mps for s in ss}):
            us = [s for s in ss if s.wind_speed_mps == u]
            st = np.array([s.strouhal for s in us])
            y = np.array([s.slope_per_rad for s in us]) * PER_DEG
            se = np.array([s.slope_se_per_rad for s in us]) * PER_DEG
            ax.errorbar(st, y, yerr=np.where(np.isfinite(se), se, 0), fmt=m, color=reds[u], ms=5,
                        capsize=2, label=f'{cfg} U = {u:g} m/s')
            ye = np.array([s.slope_eff_per_rad for s in us]) * PER_DEG
            ax.plot(st, ye, m, color=greys[u], ms=4, mfc='none')
        ax.plot([], [], m, color='0.5', mfc='none', label=f'{cfg}: scaled by u_eff ({eff})')
        st_all = np.array([s.strouhal for s in ss])
        a0s = [s.a0_per_rad for s in ss if math.isfinite(s.a0_per_rad)]
        if a0s:
            se = float(ss[0].extra.get('a0_se_per_rad', math.nan))
            _model_curves(ax, a0s[0], rig, float(np.nanmax(st_all)), convention,
                          f'{cfg}: ' if len(preferred(slopes)) > 1 else '', eff,
                          (a0s[0] - se, a0s[0] + se) if math.isfinite(se) else None)
        key = (cfg, ss[0].body_subtracted)
        _fit_curve(ax, fits.data.get(key), st_all, ':', 'tab:red', f'{cfg} data fit')
        _fit_curve(ax, fits.qsbe.get(key), st_all, '-.', '0.3', f'{cfg} QSBE fit')
        titles.append(f'{cfg} ({_reading(ss)}, {len(ss)} sets)')
    ax.set_xlabel(ST_LABEL)
    ax.set_ylabel(SLOPE_LABEL)
    ax.set_title('Pitch stability slope vs St: ' + '; '.join(titles) + '\n(bars: +-1 SE of the regression; '
                 f'open grey: the same slopes scaled by the effective wind, {eff} over span and cycle)',
                 fontsize=8)
    return finish(fig, ax, path, legend_size=6)


def plot_vs_st(path: Path, slopes: Sequence[SlopeRow], value: str, err: str, ylabel: str, title: str) -> Path:
    """x_AC or C_M_AC vs St, every reading (subtracted and raw) as its own series."""
    if not slopes:
        raise Skip('no stability set could be fitted')
    fig, ax = plt.subplots(figsize=(6, 4.2))
    shade_bio_band(ax)
    groups: dict[tuple, list[SlopeRow]] = defaultdict(list)
    for s in slopes:
        groups[(s.body_config, s.body_subtracted)].append(s)
    for i, ((cfg, sub), ss) in enumerate(sorted(groups.items())):
        ss.sort(key=lambda s: s.strouhal)
        st = np.array([s.strouhal for s in ss])
        y = np.array([getattr(s, value) for s in ss])
        e = np.array([cm_ac_se(s) if err == 'cm_ac_se' else getattr(s, err) for s in ss])
        ax.errorbar(st, y, yerr=np.where(np.isfinite(e), e, 0), fmt=MARKERS[i % len(MARKERS)], ms=4,
                    capsize=2, label=f'{cfg}, {"body-subtracted" if sub else "no body subtraction"}')
    ax.set_xlabel(ST_LABEL)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    return finish(fig, ax, path)


def plot_slope_eff(path: Path, slopes: Sequence[SlopeRow], options=None) -> Path:
    """Fig. stability_slopes, grey points: slopes scaled by the mean effective wind vs the plain ones."""
    if not slopes:
        raise Skip('no stability set could be fitted')
    eff = getattr(options, 'effective_wind', 'mean')
    fig, ax = plt.subplots(figsize=(6.5, 4.6))
    shade_bio_band(ax)
    for i, (cfg, ss) in enumerate(preferred(slopes).items()):
        m = MARKERS[i % len(MARKERS)]
        st = np.array([s.strouhal for s in ss])
        y = np.array([s.slope_per_rad for s in ss]) * PER_DEG
        ye = np.array([s.slope_eff_per_rad for s in ss]) * PER_DEG
        ee = np.array([s.slope_eff_se_per_rad for s in ss]) * PER_DEG
        ax.plot(st, y, m, color='tab:red', ms=4, alpha=0.5, label=f'{cfg}: by U ({_reading(ss)})')
        ax.errorbar(st, ye, yerr=np.where(np.isfinite(ee), ee, 0), fmt=m, color='0.35', ms=5, capsize=2,
                    label=f'{cfg}: by u_eff ({eff})')
        a0s = [s.a0_per_rad for s in ss if math.isfinite(s.a0_per_rad)]
        if a0s:
            ax.axhline(a0s[0] * PER_DEG, color='k', lw=0.8, ls='--', label=f'{cfg}: a0 (flat = u_eff explains all)')
    ax.set_xlabel(ST_LABEL)
    ax.set_ylabel(SLOPE_LABEL)
    ax.set_title(f'Slope re-normalised by the mean effective wind (u_eff = {eff} over span and cycle)\n'
                 'a flat grey line would mean u_eff alone explains the St dependence', fontsize=8)
    return finish(fig, ax, path)


def plot_grand_stability(path: Path, slopes: Sequence[SlopeRow]) -> Path:
    """Fig. grand_stability: (a) x_AC vs St; (b) slope about three CoM positions vs St (eq. 13)."""
    pref = preferred(slopes)
    usable = {c: [s for s in ss if math.isfinite(s.x_ac_chord) and math.isfinite(s.extra.get('cn_slope_per_rad', math.nan))]
              for c, ss in pref.items()}
    usable = {c: ss for c, ss in usable.items() if ss}
    if not usable:
        raise Skip('no set has an aerodynamic centre (needs >= 2 angles and a finite C_N slope)')
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    for i, (cfg, ss) in enumerate(usable.items()):
        m = MARKERS[i % len(MARKERS)]
        st = np.array([s.strouhal for s in ss])
        x = np.array([s.x_ac_chord for s in ss])
        xe = np.array([s.x_ac_err_chord for s in ss])
        ax1.errorbar(st, x, yerr=np.where(np.isfinite(xe), xe, 0), fmt=m, color='tab:red', ms=4, capsize=2,
                     label=f'{cfg} ({_reading(ss)})')
        glide = [s.x_ac_chord for s in ss if s.frequency_hz == 0]
        x0 = float(np.mean(glide)) if glide else float(x[np.argmin(st)])
        cases = (('(i) x_CoM = x_AC0 + 0.10 c', x0 + 0.10), ('(ii) x_CoM = x_AC0 + 0.02 c', x0 + 0.02),
                 ('(iii) x_CoM = x_AC0 - 0.10 c', x0 - 0.10))
        for (label, xc), colour in zip(cases, ('tab:purple', 'tab:orange', 'tab:green')):
            y = np.array([s.slope_per_rad + xc * s.extra['cn_slope_per_rad'] for s in ss]) * PER_DEG
            order = np.argsort(st)
            ax2.plot(st[order], y[order], m + '-', color=colour, ms=4, lw=0.8,
                     label=f'{cfg} {label} = {xc:.2f} c' if len(usable) == 1 else f'{cfg} {label}')
    ax1.set_xlabel(ST_LABEL)
    ax1.set_ylabel('x_AC [chords aft of the LE]')
    fig.suptitle('Aerodynamic centre and centre-of-mass stability: ' + ', '.join(
        f'{c} ({_reading(ss)}, {len(ss)} sets)' for c, ss in usable.items()), fontsize=9)
    shade_bio_band(ax1, label=False)
    shade_bio_band(ax2, label=False)
    ax1.set_title('(a) aerodynamic centre (bars: the paper\'s shift measure)', fontsize=9)
    ax2.axhline(0, color='k', lw=0.6)
    ax2.set_xlabel(ST_LABEL)
    ax2.set_ylabel('d C_M_CoM / d alpha [1/deg]')
    ax2.set_title('(b) stability slope about a centre of mass (negative = stable)', fontsize=9)
    return finish(fig, [ax1, ax2], path)


def plot_moment_np(path: Path, slopes: Sequence[SlopeRow]) -> Path:
    """Fig. moment_NP: (a) C_M at the AC, body-subtracted; (b) C_M at the NP, raw."""
    sub = [s for s in slopes if s.body_subtracted and math.isfinite(s.cm_ac)]
    raw = [s for s in slopes if not s.body_subtracted and math.isfinite(s.cm_ac)]
    if not sub and not raw:
        raise Skip('no set has a moment about its aerodynamic centre')
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, ss, title in ((axes[0], sub, '(a) C_M at the AC, body-subtracted'),
                          (axes[1], raw, '(b) C_M at the NP, no body subtraction')):
        shade_bio_band(ax, label=False)
        if not ss:
            ax.text(0.5, 0.5, 'no such sets in these bags\n(body-only replicates missing)' if ax is axes[0]
                    else 'no raw sets', ha='center', va='center', transform=ax.transAxes)
        for i, cfg in enumerate(sorted({s.body_config for s in ss})):
            mine = sorted((s for s in ss if s.body_config == cfg), key=lambda s: s.strouhal)
            st = np.array([s.strouhal for s in mine])
            y = np.array([s.cm_ac for s in mine])
            e = np.array([cm_ac_se(s) for s in mine])
            ax.errorbar(st, y, yerr=np.where(np.isfinite(e), e, 0), fmt=MARKERS[i % len(MARKERS)], ms=4,
                        capsize=2, color='tab:red', label=cfg)
        ax.axhline(0, color='k', lw=0.6)
        ax.set_xlabel(ST_LABEL)
        ax.set_ylabel('C_M about the AC / NP')
        ax.set_title(title + ' (+-1 SE, eq. 13)', fontsize=9)
    return finish(fig, list(axes), path)


def plot_glide(path: Path, rows: Sequence[TrialRow], slopes: Sequence[SlopeRow]) -> Path:
    """Fig. S3: gliding (f = 0) C_M_LE vs alpha per wind speed, and the glide slope vs U."""
    glide_sets = [s for ss in preferred(slopes).values() for s in ss if s.frequency_hz == 0]
    if not glide_sets:
        raise Skip('no gliding (f = 0) set in these bags')
    sub = glide_sets[0].body_subtracted
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = _u_colours([s.wind_speed_mps for s in glide_sets], 'viridis')
    for u in sorted({s.wind_speed_mps for s in glide_sets}):
        rs = sorted((r for r in rows if r.valid and r.wings_attached and not r.wind_off and r.frequency_hz == 0
                     and abs(nominal_u(r) - u) < 1e-3 and r.body_subtracted == sub), key=lambda r: r.pitch_rad)
        if rs:
            a = np.degrees([r.pitch_rad for r in rs])
            ax1.plot(a, [r.cm_le for r in rs], 'o-', ms=3, lw=0.8, color=colours[u], label=f'U = {u:g} m/s')
    if not ax1.lines:
        ax1.text(0.5, 0.5, 'no gliding trial rows given', ha='center', va='center', transform=ax1.transAxes)
    for i, cfg in enumerate(sorted({s.body_config for s in glide_sets})):
        mine = sorted((s for s in glide_sets if s.body_config == cfg), key=lambda s: s.wind_speed_mps)
        u = np.array([s.wind_speed_mps for s in mine])
        y = np.array([s.slope_per_rad for s in mine]) * PER_DEG
        e = np.array([s.slope_se_per_rad for s in mine]) * PER_DEG
        ax2.errorbar(u, y, yerr=np.where(np.isfinite(e), e, 0), fmt=MARKERS[i % len(MARKERS)], capsize=2,
                     color='tab:blue', label=f'{cfg} glide slope')
        a0 = mine[0].a0_per_rad
        if math.isfinite(a0):
            ax2.axhline(a0 * PER_DEG, color='k', ls='--', lw=0.8,
                        label=f'{cfg} a0 = {a0 * PER_DEG:.4f}/deg ({mine[0].extra.get("a0_weighting", "mean")})')
    reading = 'body-subtracted' if sub else 'no body subtraction'
    ax1.set_xlabel('angle of attack alpha [deg]')
    ax1.set_ylabel('C_M_LE (wings fixed at midstroke)')
    ax1.set_title(f'(a) gliding C_M_LE vs alpha, {reading}', fontsize=9)
    ax2.set_xlabel('wind speed U [m/s]')
    ax2.set_ylabel(SLOPE_LABEL)
    ax2.set_title('(b) glide slope vs U (Reynolds-number check; bars +-1 SE)', fontsize=9)
    return finish(fig, [ax1, ax2], path)


def plot_body_configs(path: Path, slopes: Sequence[SlopeRow]) -> Path:
    """Fig. S (half vs tail): slope vs St per body configuration, body-subtracted."""
    pref = preferred(slopes)
    if len(pref) < 2:
        raise Skip(f'only one body configuration ({", ".join(pref) or "none"}) in these bags')
    fig, ax = plt.subplots(figsize=(6.5, 4.6))
    shade_bio_band(ax)
    for i, (cfg, ss) in enumerate(pref.items()):
        st = np.array([s.strouhal for s in ss])
        y = np.array([s.slope_per_rad for s in ss]) * PER_DEG
        e = np.array([s.slope_se_per_rad for s in ss]) * PER_DEG
        ax.errorbar(st, y, yerr=np.where(np.isfinite(e), e, 0), fmt=MARKERS[i % len(MARKERS)], ms=4, capsize=2,
                    label=f'{cfg} ({_reading(ss)})')
    ax.set_xlabel(ST_LABEL)
    ax.set_ylabel(SLOPE_LABEL)
    ax.set_title('Stability slope per body configuration (bars +-1 SE)', fontsize=9)
    return finish(fig, ax, path)


def plot_variants_vs_data(path: Path, slopes: Sequence[SlopeRow], rig: Rig) -> Path:
    """Fig. S5 (model_variants): the data against the model without cos(theta), with geometric
    alpha, and without the effective wind."""
    pref = preferred(slopes)
    if not pref:
        raise Skip('no stability set could be fitted')
    cfg, ss = next(iter(pref.items()))
    a0s = [s.a0_per_rad for s in ss if math.isfinite(s.a0_per_rad)]
    if not a0s:
        raise Skip('no gliding set, so no a0 to scale the model variants')
    a0 = a0s[0]
    st = np.array([s.strouhal for s in ss])
    y = np.array([s.slope_per_rad for s in ss]) * PER_DEG
    e = np.array([s.slope_se_per_rad for s in ss]) * PER_DEG
    grid = np.linspace(1e-4, max(float(np.nanmax(st)) * 1.1, 0.05), 160)
    full = a0 * np.asarray(qsbe.slope_factor_full(grid, rig.amplitude_rad, rig.span_ratio)) * PER_DEG
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
    names = {'no_cos': '(a) no cos(theta) term', 'geometric_aoa': '(b) geometric alpha, not alpha_eff',
             'no_wind': '(c) no effective-wind term'}
    fig.suptitle(f'{cfg}, {_reading(ss)}, {len(ss)} sets: the data against the QSBE model variants '
                 f'(a0 = {a0 * PER_DEG:.4f}/deg from the gliding sets)', fontsize=9)
    for ax, v in zip(axes, ('no_cos', 'geometric_aoa', 'no_wind')):
        shade_bio_band(ax, label=False)
        var = a0 * np.asarray(qsbe.slope_factor_full(grid, rig.amplitude_rad, rig.span_ratio, v)) * PER_DEG
        ax.errorbar(st, y, yerr=np.where(np.isfinite(e), e, 0), fmt='o', color='tab:red', ms=4, capsize=2,
                    label=f'{cfg} data ({_reading(ss)})')
        ax.plot(grid, full, 'k-', lw=1, label='QSBE full')
        ax.plot(grid, var, '-', color='tab:blue', lw=1.5, label=f'QSBE {v}')
        ax.set_xlabel(ST_LABEL)
        ax.set_title(names[v], fontsize=9)
    axes[0].set_ylabel(SLOPE_LABEL)
    return finish(fig, list(axes), path)
