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


_BANNER: list[str] = []     # the provenance banner of the figures being written (simulated data)


def set_banner(text: str | None) -> None:
    """Every figure ``finish`` saves from now on carries ``text`` (None: no banner)."""
    _BANNER[:] = [text] if text else []


def finish(fig, axes, path: Path, legend_size: int = 7, legend: bool = True) -> Path:
    """Grid, legend, the provenance banner (simulated data), save at the common resolution, free."""
    for ax in (axes if isinstance(axes, (list, tuple)) else [axes]):
        ax.grid(alpha=0.3)
        if legend and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=legend_size)
    fig.tight_layout()
    if _BANNER:
        fig.subplots_adjust(top=min(fig.subplotpars.top, 0.86))
        fig.text(0.5, 0.995, _BANNER[0], ha='center', va='top', fontsize=9, color='white', weight='bold',
                 bbox=dict(facecolor='tab:red', edgecolor='none', pad=3), wrap=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def shade_bio_band(ax, label: bool = True) -> None:
    ax.axvspan(*BIO_ST, color='tab:blue', alpha=0.12, lw=0,
               label='biological St 0.2-0.4' if label else None)


def nominal_u(row) -> float:
    return row.nominal_wind_speed_mps if math.isfinite(row.nominal_wind_speed_mps) else row.wind_speed_mps
