"""One trial's conditions (the pure twin of flap_msgs/TrialSpec), on its own so that the
procedure (steps.py) and the matrix (trials.py) can both use it without importing each other."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping


@dataclass(frozen=True)
class TrialSpec:
    """One trial (the pure twin of flap_msgs/TrialSpec; SI units, radians)."""
    trial_id: str
    body_config: str
    wings_attached: bool
    wind_speed_mps: float
    frequency_hz: float        # 0 = gliding, wings held at midstroke
    pitch_rad: float
    n_wingbeats: int           # wingbeats to average (per frequency, plan.n_wingbeats_at); 0 when gliding
    duration_s: float          # window length of a gliding trial; 0 when flapping

    @property
    def gliding(self) -> bool:
        return self.frequency_hz == 0.0

    @property
    def wind_off(self) -> bool:
        """U = 0: the fan stays off; no wind check, no coefficients (mean wrenches only)."""
        return self.wind_speed_mps == 0.0

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.pitch_rad)

    def set_key(self) -> tuple[str, bool, float, float]:
        """The (body, wings, U, f) set whose angles give one stability slope."""
        return (self.body_config, self.wings_attached, self.wind_speed_mps, self.frequency_hz)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'TrialSpec':
        return cls(**{k: data[k] for k in cls.__dataclass_fields__})

    def describe(self) -> str:
        what = f'{self.frequency_hz:g} Hz, {self.n_wingbeats} wingbeats' if not self.gliding \
            else f'gliding {self.duration_s:g} s'
        wings = 'wings on' if self.wings_attached else 'body only'
        return (f'{self.trial_id}: {self.body_config}, {wings}, U={self.wind_speed_mps:g} m/s, '
                f'alpha={self.pitch_deg:+.2f} deg, {what}')
