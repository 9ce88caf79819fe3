"""Actuator limits: what a request may ask for, and the rates moves use.

Every check refuses NaN/inf and out-of-range values with a LimitError whose message names the
limit (and its parameter) so the caller knows what to change.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from flap_common.limits import MAX_ABS_PITCH_DEG, MAX_FREQUENCY_HZ, MAX_WIND_SPEED_MPS


class LimitError(ValueError):
    """A request outside the actuator limits; the message names the limit."""


@dataclass(frozen=True)
class MotorLimits:
    """Wingbeat and pitch limits (SI units, radians). Defaults: the paper's rig."""

    max_frequency_hz: float = MAX_FREQUENCY_HZ             # wingbeat frequency 0..max
    acceleration_hzps: float = 2.0            # ramp rate for set_wingbeat and stop
    estop_deceleration_hzps: float = 10.0     # fastest safe stop of the wings
    pitch_min_rad: float = math.radians(-MAX_ABS_PITCH_DEG)
    pitch_max_rad: float = math.radians(MAX_ABS_PITCH_DEG)
    pitch_margin_rad: float = math.radians(1.0)  # accepted beyond the range (trim, offsets)
    pitch_rate_radps: float = math.radians(5.0)

    def __post_init__(self) -> None:
        for name in ('max_frequency_hz', 'acceleration_hzps', 'estop_deceleration_hzps',
                     'pitch_rate_radps'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise LimitError(f'motor limits: {name} must be a positive number, got {value!r}')
        if not (math.isfinite(self.pitch_margin_rad) and self.pitch_margin_rad >= 0):
            raise LimitError(f'motor limits: pitch_margin_rad must be >= 0, got {self.pitch_margin_rad!r}')
        if not (math.isfinite(self.pitch_min_rad) and math.isfinite(self.pitch_max_rad)
                and self.pitch_min_rad < self.pitch_max_rad):
            raise LimitError('motor limits: need pitch_min_rad < pitch_max_rad, got '
                             f'{self.pitch_min_rad!r}, {self.pitch_max_rad!r}')
        if self.estop_deceleration_hzps < self.acceleration_hzps:
            raise LimitError('motor limits: estop_deceleration_hzps must be >= acceleration_hzps '
                             '(the e-stop is the fastest stop)')

    def check_frequency(self, frequency_hz: float) -> float:
        """Return the frequency if 0 <= f <= max_frequency_hz, else raise LimitError."""
        return _non_negative_up_to(frequency_hz, 'wingbeat frequency', 'Hz', self.max_frequency_hz,
                                   'max_frequency_hz', ' (use 0 to stop)')

    def check_pitch(self, pitch_rad: float) -> float:
        """Return the pitch if inside [min - margin, max + margin], else raise LimitError."""
        p = _finite(pitch_rad, 'pitch', 'rad')
        lo = self.pitch_min_rad - self.pitch_margin_rad
        hi = self.pitch_max_rad + self.pitch_margin_rad
        if not (lo <= p <= hi):
            raise LimitError(
                f'pitch {p:.4f} rad ({math.degrees(p):.2f} deg) refused: outside the pitch range '
                f'[{lo:.4f}, {hi:.4f}] rad = [{math.degrees(lo):.2f}, {math.degrees(hi):.2f}] deg '
                '(pitch_min_deg/pitch_max_deg plus pitch_margin_deg)')
        return p


@dataclass(frozen=True)
class TunnelLimits:
    """Freestream limits of the tunnel fan."""

    max_wind_speed_mps: float = MAX_WIND_SPEED_MPS

    def __post_init__(self) -> None:
        value = self.max_wind_speed_mps
        if not (math.isfinite(value) and value > 0):
            raise LimitError(f'tunnel limits: max_wind_speed_mps must be a positive number, got {value!r}')

    def check_wind_speed(self, wind_speed_mps: float) -> float:
        """Return the speed if 0 <= U <= max_wind_speed_mps, else raise LimitError."""
        return _non_negative_up_to(wind_speed_mps, 'wind speed', 'm/s', self.max_wind_speed_mps,
                                   'max_wind_speed_mps')


def _non_negative_up_to(value: float, what: str, unit: str, limit: float, limit_name: str,
                        below_hint: str = '') -> float:
    """``value`` if finite and 0 <= value <= limit, else LimitError naming the limit."""
    v = _finite(value, what, unit)
    if v < 0.0:
        raise LimitError(f'{what} {v} {unit} refused: below 0 {unit}{below_hint}')
    if v > limit:
        raise LimitError(f'{what} {v} {unit} refused: above the limit {limit_name} = {limit} {unit}')
    return v


def _finite(value: float, what: str, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise LimitError(f'{what} {value!r} refused: not a number (give a value in {unit})') from None
    if not math.isfinite(v):
        raise LimitError(f'{what} {v} refused: not a finite number (give a value in {unit})')
    return v
