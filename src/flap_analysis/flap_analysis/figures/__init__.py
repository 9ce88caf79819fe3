"""PNG figures like the paper's (matplotlib, Agg backend); plots show degrees and say so.

flap-analyze always writes ``cm_le_vs_alpha``, ``slope_vs_strouhal``, ``x_ac_vs_strouhal`` and
``cm_ac_vs_strouhal``; ``paper=True`` (``--figures paper``) adds every other data figure of the
paper the bags support, and reports the ones they do not with the reason. flap-qsbe
``--figures DIR`` writes the model-only figures (:mod:`.model`). Each written figure carries the
caption line summary.md prints, naming the paper's figure.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

from flap_common.rig import Rig

from ..records import SlopeRow, TrialRow
from . import data
from ._common import Figure, set_banner
from .data import Skip, choose_wind_speed  # noqa: F401
from .model import write_model_figures  # noqa: F401


def _jobs(rows, slopes, rig, fits, options, paper: bool):
    yield ('cm_le_vs_alpha.png', 'Fig. dMda_Hz: C_M_LE vs alpha for every frequency at one wind speed, +-1 SD',
           lambda p: data.plot_cm_vs_alpha(p, rows))
    yield ('slope_vs_strouhal.png', 'Fig. stability_slopes: slope vs St for every (U, f), QSBE full and reduced, '
           'power laws of data and model', lambda p: data.plot_slopes(p, slopes, rig, fits, options))
    yield ('x_ac_vs_strouhal.png', 'Fig. grand_stability a: aerodynamic centre vs St, subtracted and raw',
           lambda p: data.plot_vs_st(p, slopes, 'x_ac_chord', 'x_ac_err_chord', 'x_AC [chords aft of the LE]',
                                     'Aerodynamic centre / neutral point (bars: the paper\'s shift measure)'))
    yield ('cm_ac_vs_strouhal.png', 'Fig. moment_NP: C_M at the AC (subtracted) and NP (raw) vs St',
           lambda p: data.plot_vs_st(p, slopes, 'cm_ac', 'cm_ac_se', 'C_M about the AC / NP',
                                     'Pitch moment about the aerodynamic centre / neutral point (+-1 SE)'))
    if not paper:
        return
    yield ('slope_eff_vs_strouhal.png', 'Fig. stability_slopes, grey points: slopes scaled by the mean effective wind',
           lambda p: data.plot_slope_eff(p, slopes, options))
    yield ('grand_stability.png', 'Fig. grand_stability: x_AC vs St (a), slope about three centres of mass (b)',
           lambda p: data.plot_grand_stability(p, slopes))
    yield ('moment_np.png', 'Fig. moment_NP a, b: C_M at the AC body-subtracted (a), at the NP raw (b)',
           lambda p: data.plot_moment_np(p, slopes))
    yield ('glide_slope_vs_u.png', 'Fig. S3: gliding C_M_LE vs alpha per U and the glide slope vs U (Reynolds check)',
           lambda p: data.plot_glide(p, rows, slopes))
    yield ('body_configs.png', 'Fig. S (half vs tail): slope vs St per body configuration',
           lambda p: data.plot_body_configs(p, slopes))
    yield ('model_variants_vs_data.png', 'Fig. S5 (model_variants): the data against three model variants',
           lambda p: data.plot_variants_vs_data(p, slopes, rig))


def write_figures(out_dir: Path, rows: Sequence[TrialRow], slopes: Sequence[SlopeRow], rig: Rig,
                  fits, paper: bool = False, options=None,
                  banner: Optional[str] = None) -> tuple[list[Figure], list[tuple[str, str]]]:
    """Figures into ``out_dir``: (written Figures, [(file, why not drawn)]). ``banner`` (the
    provenance's, for simulated data) is drawn across the top of every figure."""
    out_dir = Path(out_dir)
    written, skipped = [], []
    set_banner(banner)
    try:
        for name, caption, draw in _jobs(rows, slopes, rig, fits, options, paper):
            try:
                written.append(Figure(draw(out_dir / name), caption))
            except Skip as why:
                skipped.append((name, f'{caption.split(":")[0]}: {why}'))
    finally:
        set_banner(None)
    return written, skipped
