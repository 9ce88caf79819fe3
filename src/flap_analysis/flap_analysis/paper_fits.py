"""The campaign's slope sets as the paper reports them: body-subtracted AND raw, with options.

Every wings-on set is fitted twice where it can be: raw (the measured coefficients,
``body_subtracted`` false; the paper's Fig. moment_NP b) and body-subtracted (where body-only
replicates exist; the rest of the paper). Wind-off trials never enter a set; with
``wind_off_subtract`` their mean wrench is first removed from the matching wind-on trials.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional

from flap_common.rig import Rig

from . import stability
from .fits import CampaignFits, campaign_fits
from .records import SlopeRow, TrialRow


@dataclass(frozen=True)
class FitOptions:
    """How the paper's ambiguous choices are read (defaults: what the paper printed, as the lab's
    compareStabilityUI.m computes it; summary.md names each choice)."""

    weighted_power_law: bool = False                               # lab: unweighted 'power2'
    a0_weighting: Literal['mean', 'weighted'] = 'mean'             # lab: plain mean of the glides
    # the paper's dashed line a0 (0.93 + 3.95 St^2) in Table 1's St (the 11-63 % gains of its text
    # need 'small_angle'; summary.md reports the gains both ways)
    reduced_convention: Literal['small_angle', 'as_plotted'] = stability.PAPER_REDUCED_CONVENTION
    effective_wind: Literal['rms', 'mean'] = stability.PAPER_EFFECTIVE_WIND   # lab: mean(u_rel, "all")
    wind_off_subtract: bool = False
    gravity_model: bool = False          # tare.when model: subtract the gravity model (gravity_model.py)
    drift_chain: bool = False            # model_scope wind_speed: drift from the offsets' chain (drift_chain.py)
    se_target_per_rad: Optional[float] = None
    pitch_inertia_kgm2: Optional[float] = None                    # for f / f_n (calc_nat_freq.m)
    sensor_accuracy_pct_fs: Optional[float] = None                 # the certificate's, for the budget


def fit_rows(fitted: list[TrialRow], measured: list[TrialRow]) -> list[TrialRow]:
    """Rows for the set fits: every valid wind-on wings-on row raw, plus the body-subtracted ones.

    ``fitted`` are the campaign's rows after body subtraction, ``measured`` all its rows.
    """
    raw = [r for r in measured if r.valid and r.wings_attached and not r.wind_off and not r.body_subtracted]
    return raw + [r for r in fitted if r.body_subtracted and not r.wind_off]


def fit_slopes(fitted: list[TrialRow], measured: list[TrialRow], rig: Rig,
               options: FitOptions = FitOptions(), notes: Optional[list] = None) -> tuple[list[SlopeRow], CampaignFits]:
    """(SlopeRows of every set, raw and subtracted; the power-law fits of data and QSBE)."""
    rows = fit_rows(fitted, measured)
    slopes = stability.fit_sets(rows, rig, se_target=options.se_target_per_rad,
                                a0_weighting=options.a0_weighting,
                                reduced_convention=options.reduced_convention,
                                effective_wind=options.effective_wind)
    from .paper_tables import enrich
    enrich(slopes, rows, rig, a0_weighting=options.a0_weighting,
           pitch_inertia_kgm2=options.pitch_inertia_kgm2)
    return slopes, campaign_fits(slopes, options.weighted_power_law, notes)
