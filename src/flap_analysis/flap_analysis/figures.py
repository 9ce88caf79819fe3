"""PNG figures like the paper's (matplotlib, Agg backend); plots show degrees and say so.

- ``cm_le_vs_alpha.png``: cycle-averaged C_M_LE vs alpha per frequency at one U (+-1 SD bars).
- ``slope_vs_strouhal.png``: slope vs St (+-1 SE), QSBE full (solid) and reduced (dashed) given
  a0, power-law fit a St^b + c of the flapping data, and the slopes re-normalised by the mean
  effective wind (grey).
- ``x_ac_vs_strouhal.png``: aerodynamic centre (chords aft of the LE) with the paper's error bars.
- ``cm_ac_vs_strouhal.png``: C_M about the AC with its SE.
"""
from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Optional, Sequence

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flap_common.rig import Rig  # noqa: E402

from .records import SlopeRow, TrialRow  # noqa: E402

PER_DEG = math.pi / 180.0
MARKERS = 'osD^v<>ph'


def choose_wind_speed(rows: Sequence[TrialRow]) -> Optional[float]:
    """The nominal U with the most distinct frequencies among wings-on rows (ties: lowest U)."""
    freqs: dict[float, set] = defaultdict(set)
    for r in rows:
        if r.valid and r.wings_attached:
            u = r.nominal_wind_speed_mps if math.isfinite(r.nominal_wind_speed_mps) else r.wind_speed_mps
            freqs[round(u, 3)].add(round(r.frequency_hz, 3))
    if not freqs:
        return None
    return sorted(freqs, key=lambda u: (-len(freqs[u]), u))[0]


def plot_cm_vs_alpha(path: Path, rows: Sequence[TrialRow], wind_speed: Optional[float] = None) -> Optional[Path]:
    wind_speed = choose_wind_speed(rows) if wind_speed is None else wind_speed
    if wind_speed is None:
        return None
    fig, ax = plt.subplots(figsize=(6, 4.5))
    groups: dict[tuple, list[TrialRow]] = defaultdict(list)
    for r in rows:
        u = r.nominal_wind_speed_mps if math.isfinite(r.nominal_wind_speed_mps) else r.wind_speed_mps
        if r.valid and r.wings_attached and abs(u - wind_speed) < 1e-3:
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
    ax.set_title(f'U = {wind_speed:g} m/s{", body subtracted" if sub else ""} (bars: +-1 SD across wingbeats)',
                 fontsize=10)
    return _finish(fig, ax, path, legend_size=7)


def _finish(fig, ax, path: Path, legend_size: int) -> Path:
    """Grid, legend, save at the figures' common resolution, free the figure."""
    ax.grid(alpha=0.3)
    ax.legend(fontsize=legend_size)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _by_config(slopes: Sequence[SlopeRow]) -> dict[tuple, list[SlopeRow]]:
    out: dict[tuple, list[SlopeRow]] = defaultdict(list)
    for s in slopes:
        out[(s.body_config, s.body_subtracted)].append(s)
    for v in out.values():
        v.sort(key=lambda s: (s.strouhal, s.wind_speed_mps))
    return out


def plot_slopes(path: Path, slopes: Sequence[SlopeRow], rig: Rig, power_fits: dict) -> Optional[Path]:
    if not slopes:
        return None
    from . import qsbe
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    for i, ((cfg, sub), ss) in enumerate(sorted(_by_config(slopes).items())):
        label = f'{cfg}{"" if sub else " (no body subtraction)"}'
        m = MARKERS[i % len(MARKERS)]
        st = np.array([s.strouhal for s in ss])
        y = np.array([s.slope_per_rad for s in ss]) * PER_DEG
        se = np.array([s.slope_se_per_rad for s in ss]) * PER_DEG
        ax.errorbar(st, y, yerr=np.where(np.isfinite(se), se, 0), fmt=m, color='tab:red', ms=4,
                    capsize=2, label=f'{label}: data (U)')
        ye = np.array([s.slope_eff_per_rad for s in ss]) * PER_DEG
        ax.plot(st, ye, m, color='0.5', ms=4, mfc='none', label=f'{label}: data (mean u_eff)')
        a0s = [s.a0_per_rad for s in ss if math.isfinite(s.a0_per_rad)]
        if a0s and np.isfinite(st).any():
            a0 = a0s[0]
            grid = np.linspace(1e-4, max(float(np.nanmax(st)) * 1.1, 0.05), 120)
            full = a0 * np.asarray(qsbe.slope_factor_full(grid, rig.amplitude_rad, rig.span_ratio))
            red = a0 * np.asarray(qsbe.slope_factor_reduced(grid, rig.amplitude_rad, rig.span_ratio))
            ax.plot(grid, full * PER_DEG, '-', color='k', lw=1, label=f'{label}: QSBE full')
            ax.plot(grid, red * PER_DEG, '--', color='k', lw=1, label=f'{label}: QSBE reduced')
            ax.plot([0], [a0 * PER_DEG], 'k*', ms=7)
        fit = power_fits.get((cfg, sub))
        if fit is not None:
            flapping = st[np.isfinite(st) & (st > 0)]
            # only over the flapping points it was fitted to: St -> 0 is gliding, not the fit's
            grid = np.linspace(float(flapping.min()), float(flapping.max()), 120)
            ax.plot(grid, fit(grid) * PER_DEG, ':', color='tab:red', lw=1.5,
                    label=f'{label}: {fit.a * PER_DEG:.3g} St^{fit.b:.2f} {fit.c * PER_DEG:+.3g}')
    ax.set_xlabel('Strouhal number St = 2 R sin(theta_m) f / U')
    ax.set_ylabel('d C_M_LE / d alpha [1/deg]')
    ax.set_title('Pitch stability slope (bars: +-1 SE)', fontsize=10)
    return _finish(fig, ax, path, legend_size=6)


def _plot_vs_st(path: Path, slopes: Sequence[SlopeRow], value: str, err: str, ylabel: str,
                title: str) -> Optional[Path]:
    if not slopes:
        return None
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for i, ((cfg, sub), ss) in enumerate(sorted(_by_config(slopes).items())):
        st = np.array([s.strouhal for s in ss])
        y = np.array([getattr(s, value) for s in ss])
        e = np.array([getattr(s, err) for s in ss])
        ax.errorbar(st, y, yerr=np.where(np.isfinite(e), e, 0), fmt=MARKERS[i % len(MARKERS)], ms=4,
                    capsize=2, label=f'{cfg}{"" if sub else " (no body subtraction)"}')
    ax.set_xlabel('Strouhal number St')
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    return _finish(fig, ax, path, legend_size=7)


def write_figures(out_dir: Path, rows: Sequence[TrialRow], slopes: Sequence[SlopeRow], rig: Rig,
                  power_fits: dict) -> list[Path]:
    """All figures into ``out_dir``; returns the paths written (a figure without data is skipped)."""
    out_dir = Path(out_dir)
    paths = [
        plot_cm_vs_alpha(out_dir / 'cm_le_vs_alpha.png', rows),
        plot_slopes(out_dir / 'slope_vs_strouhal.png', slopes, rig, power_fits),
        _plot_vs_st(out_dir / 'x_ac_vs_strouhal.png', slopes, 'x_ac_chord', 'x_ac_err_chord',
                    'x_AC [chords aft of the LE]', 'Aerodynamic centre (error: paper\'s shift measure)'),
        _plot_vs_st(out_dir / 'cm_ac_vs_strouhal.png', slopes, 'cm_ac', 'cm_ac_se', 'C_M_AC',
                    'Pitch moment about the aerodynamic centre (+-1 SE)'),
    ]
    return [p for p in paths if p is not None]
