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
    """How the paper's ambiguous choices are read (defaults: the lab's scripts)."""

    weighted_power_law: bool = False                               # lab: unweighted 'power2'
    a0_weighting: Literal['mean', 'weighted'] = 'mean'             # lab: plain mean of the glides
    reduced_convention: Literal['small_angle', 'as_plotted'] = 'small_angle'
    effective_wind: Literal['rms', 'mean'] = 'rms'                 # eq. 12's closed form is the RMS
    wind_off_subtract: bool = False
    se_target_per_rad: Optional[float] = None


def fit_rows(fitted: list[TrialRow], measured: list[TrialRow]) -> list[TrialRow]:
    """Rows for the set fits: every valid wind-on wings-on row raw, plus the body-subtracted ones.

    ``fitted`` are the campaign's rows after body subtraction, ``measured`` all its rows.
    """
    raw = [r for r in measured if r.valid and r.wings_attached and not r.wind_off and not r.body_subtracted]
    return raw + [r for r in fitted if r.body_subtracted and not r.wind_off]


def fit_slopes(fitted: list[TrialRow], measured: list[TrialRow], rig: Rig,
               options: FitOptions = FitOptions(), notes: Optional[list] = None) -> tuple[list[SlopeRow], CampaignFits]:
    """(SlopeRows of every set, raw and subtracted; the power-law fits of data and QSBE)."""
    slopes = stability.fit_sets(fit_rows(fitted, measured), rig, se_target=options.se_target_per_rad,
                                a0_weighting=options.a0_weighting,
                                reduced_convention=options.reduced_convention,
                                effective_wind=options.effective_wind)
    return slopes, campaign_fits(slopes, options.weighted_power_law, notes)
