"""Simulated pitch arm (model positioning system): finite slew rate, then a settle time."""
from __future__ import annotations

import math

from flap_motor.backends.base import no_confirmation

from flap_common.timeutil import NS


class SimPitchArm:
    """Moves at ``rate_radps`` towards the setpoint; settled ``settle_s`` after arriving."""

    simulated = True
    hold = ''
    prompts: list[str] = []       # never any: nothing for the operator to do

    def __init__(self, t_ns: int, rate_radps: float, settle_s: float, pitch_rad: float = 0.0) -> None:
        if not (rate_radps > 0 and math.isfinite(rate_radps)):
            raise ValueError(f'pitch rate must be > 0 rad/s, got {rate_radps!r}')
        if not (settle_s >= 0 and math.isfinite(settle_s)):
            raise ValueError(f'pitch settle time must be >= 0 s, got {settle_s!r}')
        self.rate = rate_radps
        self.settle_ns = int(round(settle_s * NS))
        self._start_ns = int(t_ns)
        self._start = pitch_rad
        self.setpoint = pitch_rad
        self._arrive_ns = int(t_ns) - self.settle_ns    # at rest and settled at start

    def command(self, t_ns: int, pitch_rad: float) -> None:
        """Move from wherever the arm is at ``t_ns`` to ``pitch_rad``."""
        here = self.position(t_ns)
        self._start_ns, self._start, self.setpoint = int(t_ns), here, pitch_rad
        self._arrive_ns = int(t_ns) + int(round(abs(pitch_rad - here) / self.rate * NS))

    def position(self, t_ns: int) -> float:
        if t_ns >= self._arrive_ns:
            return self.setpoint
        step = self.rate * (t_ns - self._start_ns) / NS
        return self._start + math.copysign(step, self.setpoint - self._start)

    def settled(self, t_ns: int) -> bool:
        return t_ns >= self._arrive_ns + self.settle_ns

    def update(self, t_ns: int) -> str:
        return ''

    def confirm(self, t_ns: int) -> str:
        raise RuntimeError(no_confirmation('sim'))

    def close(self) -> None:
        pass
