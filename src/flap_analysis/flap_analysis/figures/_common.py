"""Shared plotting helpers: Agg backend, the Figure record, degrees and the paper's St band."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402,F401

PER_DEG = math.pi / 180.0
MARKERS = 'osD^v<>ph'
BIO_ST = (0.2, 0.4)          # the biologically relevant Strouhal band (Taylor et al. 2003)
ST_LABEL = 'Strouhal number St = 2 R sin(theta_m) f / U'
SLOPE_LABEL = 'd C_M_LE / d alpha [1/deg]'


@dataclass(frozen=True)
class Figure:
    """A written PNG and the caption line summary.md prints for it (naming the paper's figure)."""

    path: Path
    caption: str

    @property
    def name(self) -> str:
        return self.path.name


def finish(fig, axes, path: Path, legend_size: int = 7, legend: bool = True) -> Path:
    """Grid, legend, save at the figures' common resolution, free the figure."""
    for ax in (axes if isinstance(axes, (list, tuple)) else [axes]):
        ax.grid(alpha=0.3)
        if legend and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=legend_size)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def shade_bio_band(ax, label: bool = True) -> None:
    ax.axvspan(*BIO_ST, color='tab:blue', alpha=0.12, lw=0,
               label='biological St 0.2-0.4' if label else None)


def nominal_u(row) -> float:
    return row.nominal_wind_speed_mps if math.isfinite(row.nominal_wind_speed_mps) else row.wind_speed_mps
