"""The live slope-vs-St figure (as the paper's Fig. 4): data +- SE, QSBE full and reduced curves.

a0 per body_config is recovered from the published predictions (qsbe_full / factor_full(St));
the figure is written atomically (temp file + rename) so a viewer never sees half a PNG.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Iterable, Mapping, Optional

import numpy as np

from . import qsbe

DEG = math.pi / 180.0


def a0_by_config(rows: Iterable[Mapping], amplitude_rad: float, span_ratio: float) -> dict[str, float]:
    """a0 [1/rad] per config from any set with a finite full-model prediction."""
    out: dict[str, float] = {}
    for r in rows:
        st, full = float(r['strouhal']), float(r['qsbe_full_per_rad'])
        if r['body_config'] in out or not (math.isfinite(st) and math.isfinite(full) and st >= 0):
            continue
        out[r['body_config']] = full / float(qsbe.slope_factor_full(st, amplitude_rad, span_ratio))
    return out


def write_slope_plot(rows: list[Mapping], path: os.PathLike, amplitude_rad: float = qsbe.DEFAULT_AMPLITUDE_RAD,
                     span_ratio: float = qsbe.DEFAULT_SPAN_RATIO, title: Optional[str] = None) -> Path:
    """Write the PNG at ``path`` (created or replaced) and return its path."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7.0, 4.5), dpi=100)
    configs = sorted({str(r['body_config']) for r in rows})
    markers = dict(zip(configs, 'osD^v<>p*h'))
    speeds = sorted({float(r['wind_speed_mps']) for r in rows})
    cmap = plt.get_cmap('Reds')
    colour = {u: cmap(0.45 + 0.5 * i / max(len(speeds) - 1, 1)) for i, u in enumerate(speeds)}
    for r in rows:
        st, s, se = float(r['strouhal']), float(r['slope_per_rad']) * DEG, float(r['slope_se_per_rad']) * DEG
        if not (math.isfinite(st) and math.isfinite(s)):
            continue
        ax.errorbar([st], [s], yerr=[se] if math.isfinite(se) else None, fmt=markers[str(r['body_config'])],
                    color=colour[float(r['wind_speed_mps'])], ms=5, capsize=2, lw=1)
    st_max = max([float(r['strouhal']) for r in rows if math.isfinite(float(r['strouhal']))] + [0.5])
    grid = np.linspace(1e-3, 1.05 * st_max, 200)
    for config, a0 in sorted(a0_by_config(rows, amplitude_rad, span_ratio).items()):
        full = a0 * DEG * qsbe.slope_factor_full(grid, amplitude_rad, span_ratio)
        red = a0 * DEG * qsbe.slope_factor_reduced(grid, amplitude_rad, span_ratio)
        ax.plot(grid, full, 'k-', lw=1, label=f'QSBE full ({config})')
        ax.plot(grid, red, 'k--', lw=1, label=f'QSBE reduced ({config})')
        ax.plot([0], [a0 * DEG], 'k+', ms=8)
    for u in speeds:
        ax.plot([], [], 'o', color=colour[u], label=f'U = {u:g} m/s')
    ax.set_xlabel('St = 2 R sin(theta_m) f / U')
    ax.set_ylabel('dC_M_LE / dalpha  [1/deg]')
    ax.set_title(title or 'Pitch stability slope vs Strouhal number (live)')
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc='lower left')
    fig.tight_layout()
    tmp = path.with_name(f'.{path.name}.tmp.png')
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)
    return path
