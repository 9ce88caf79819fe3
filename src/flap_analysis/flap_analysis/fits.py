"""The campaign-level fits as the paper made them: power laws of the stability slope vs St.

``power_fits`` fits slope = a St^b + c to the flapping sets (St > 0) of each (body_config,
body_subtracted) group, pooled over wind speeds. Unweighted least squares is the default, as the
lab's ``fit(St, slope, 'power2')`` does; ``weighted=True`` weights each set by 1/SE^2.
``qsbe_power_fits`` fits the same law to the full QSBE prediction at the same (U, f) points
(the paper's "QSBE flapping data": -0.082 St^1.77 - 0.028 per degree beside the experiment's
-0.087 St^1.66 - 0.027).
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Iterable, Optional

from .records import SlopeRow
from .stability import PowerLawFit, power_law_fit

PER_DEG = math.pi / 180.0


@dataclass
class CampaignFits:
    """Power laws keyed (body_config, body_subtracted): of the data and of the full QSBE model."""

    data: dict = field(default_factory=dict)
    qsbe: dict = field(default_factory=dict)
    weighted: bool = False


def _groups(slopes: Iterable[SlopeRow], value: str) -> dict[tuple, list[SlopeRow]]:
    groups: dict[tuple, list[SlopeRow]] = defaultdict(list)
    for s in slopes:
        if s.frequency_hz > 0 and math.isfinite(getattr(s, value)) and math.isfinite(s.strouhal) and s.strouhal > 0:
            groups[(s.body_config, s.body_subtracted)].append(s)
    return groups


def power_fits(slopes: Iterable[SlopeRow], weighted: bool = False,
               notes: Optional[list] = None) -> dict[tuple, PowerLawFit]:
    """{(body_config, body_subtracted): a St^b + c} over the flapping sets (>= 4 needed)."""
    out = {}
    for key, ss in _groups(slopes, 'slope_per_rad').items():
        ses = [s.slope_se_per_rad for s in ss]
        sigma = None
        if weighted:
            if all(math.isfinite(x) and x > 0 for x in ses):
                sigma = ses
            elif notes is not None:
                notes.append(f'power-law fit for {_name(key)}: some slope SEs are missing, fitted unweighted')
        try:
            out[key] = power_law_fit([s.strouhal for s in ss], [s.slope_per_rad for s in ss], sigma=sigma)
        except (ValueError, RuntimeError) as exc:
            if notes is not None:
                notes.append(f'power-law fit for {_name(key)} skipped: {exc}')
    return out


def qsbe_power_fits(slopes: Iterable[SlopeRow], notes: Optional[list] = None) -> dict[tuple, PowerLawFit]:
    """The same unweighted power law fitted to the full QSBE slopes at the sets' own St."""
    out = {}
    for key, ss in _groups(slopes, 'qsbe_full_per_rad').items():
        try:
            out[key] = power_law_fit([s.strouhal for s in ss], [s.qsbe_full_per_rad for s in ss])
        except (ValueError, RuntimeError) as exc:
            if notes is not None:
                notes.append(f'QSBE power-law fit for {_name(key)} skipped: {exc}')
    return out


def campaign_fits(slopes: list[SlopeRow], weighted: bool = False, notes: Optional[list] = None) -> CampaignFits:
    return CampaignFits(power_fits(slopes, weighted, notes), qsbe_power_fits(slopes, notes), weighted)


def _name(key: tuple) -> str:
    return f'{key[0]}{"" if key[1] else " (no body subtraction)"}'


def per_degree(fit: PowerLawFit) -> str:
    """'a St^b + c' per degree, the paper's form: '-0.087 St^1.66 - 0.027'."""
    a, c = fit.a * PER_DEG, fit.c * PER_DEG
    return f'{a:.3f} St^{fit.b:.2f} {"-" if c < 0 else "+"} {abs(c):.3f}'
