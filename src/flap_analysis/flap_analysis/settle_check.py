"""Did the wings settle before the window? The night's own check of a plan's settle after spin-up.

A window that starts before the flow and the rig have reached their periodic state carries a
transient in its first wingbeats. Per trial, ``settle_z`` compares the mean C_M_LE of the first
``first_wingbeats`` wingbeats with the mean of the rest, in units of that difference's standard
error from the window's own wingbeat-to-wingbeat scatter. Without a transient z has mean 0
whatever the serial correlation; a transient shifts it the same way in every trial, so averaging
z over a night's thousands of windows sees a transient far below one trial's noise. The mean's
SE comes from the spread of z itself (serial correlation widens z, not its mean).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

FIRST_WINGBEATS = 5     # the wingbeats a too-short settle would spoil
MIN_TRIALS = 20         # below this the night's mean z is not reported
FLAG_Z = 3.0            # |mean z| / SE(mean z) beyond which the settle is called too short


def settle_z(per_wingbeat: np.ndarray, first_wingbeats: int = FIRST_WINGBEATS) -> float:
    """(mean of the first k - mean of the rest) / its SE, k = min(first_wingbeats, n // 4);
    NaN when the window has fewer than 8 wingbeats or no scatter."""
    x = np.asarray(per_wingbeat, dtype=float).reshape(-1)
    n = x.size
    k = min(int(first_wingbeats), n // 4)
    if n < 8 or k < 2:
        return math.nan
    sd = float(np.std(x, ddof=1))
    if not (math.isfinite(sd) and sd > 0):
        return math.nan
    return float((x[:k].mean() - x[k:].mean()) / (sd * math.sqrt(1.0 / k + 1.0 / (n - k))))


def settle_lines(rows: Sequence) -> tuple[list[str], list[str]]:
    """(summary lines, problems) of the night's settle check over the valid flapping rows."""
    z = np.array([r.settle_z for r in rows if r.valid and math.isfinite(getattr(r, 'settle_z', math.nan))])
    if z.size < MIN_TRIALS:
        return [], []
    mean, se = float(z.mean()), float(z.std(ddof=1) / math.sqrt(z.size))
    t = mean / se if se > 0 else math.nan
    text = (f'Settle check (after spin-up): the first {FIRST_WINGBEATS} wingbeats of each window '
            f'against the rest, mean z = {mean:+.3f} +- {se:.3f} over {z.size} flapping trials '
            f'(t = {t:+.1f}; 0 when the flow had settled before START).')
    problems = []
    if math.isfinite(t) and abs(t) > FLAG_Z:
        problems.append(f'settle check: the first {FIRST_WINGBEATS} wingbeats of the windows differ from '
                        f'the rest (mean z = {mean:+.3f}, t = {t:+.1f} over {z.size} trials): the settle '
                        'after spin-up (settle.wingbeat_s) is too short for this rig; lengthen it')
    return [text, ''], problems
