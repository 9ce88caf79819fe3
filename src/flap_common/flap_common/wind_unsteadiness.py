"""The slow wander of a tunnel's mean speed about its setpoint, for the simulated rig.

A fan held at a constant drive does not hold the flow: the air warms, the belt and the motor
slip, the room's pressure moves. A closed-return tunnel of the lab's size wanders by a few
tenths of a percent over minutes, so a flapping trial does not meet exactly the wind of its
gliding twin a minute earlier and the analysis must use the U measured in each window.

``WindUnsteadiness.factor(t_ns)`` is the ratio of the actual to the steady speed at host time
``t_ns``: one plus a sum of incommensurate slow sinusoids (periods of 1.5 to 20 minutes) with
phases drawn from ``seed``, scaled so that its rms deviation is ``rms_fraction``. It is a pure
function of time, so any process (the sim tunnel, the sim DAQ's own fan model) that asks at the
same instant with the same seed gets the same air.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from flap_common.timeutil import NS

PERIODS_S = (97.0, 331.0, 1201.0)        # incommensurate: the sum never repeats within a night
WEIGHTS = (0.3, 0.6, 1.0)                # the slower components carry more of the wander


@dataclass(frozen=True)
class WindUnsteadiness:
    """The tunnel's slow speed wander: ``factor(t_ns)`` = actual / steady speed."""
    rms_fraction: float = 0.0
    seed: int = 0
    _terms: tuple[tuple[float, float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rms_fraction) and 0.0 <= self.rms_fraction < 0.1):
            raise ValueError(f'wind unsteadiness must be a fraction in [0, 0.1), got {self.rms_fraction!r}')
        rng = random.Random(self.seed)
        norm = math.sqrt(sum(w * w for w in WEIGHTS) / 2.0)     # rms of the unscaled sum
        terms = tuple((self.rms_fraction * w / norm, 2.0 * math.pi / p, rng.uniform(0.0, 2.0 * math.pi))
                      for w, p in zip(WEIGHTS, PERIODS_S))
        object.__setattr__(self, '_terms', terms)

    @property
    def peak_fraction(self) -> float:
        """The largest deviation the factor can reach (the sum of the amplitudes)."""
        return sum(a for a, _, _ in self._terms)

    def factor(self, t_ns: int) -> float:
        if self.rms_fraction == 0.0:
            return 1.0
        t = int(t_ns) / NS
        return 1.0 + sum(a * math.sin(w * t + ph) for a, w, ph in self._terms)
