"""A tunnel fan's mean air speed after a setpoint change: a first-order lag.

The simulated tunnel (flap_motor) and the sim DAQ's own pitot model (flap_daq) both model the
fan this way; this is the one place the law lives.
"""
from __future__ import annotations

import math

from flap_common.timeutil import NS


class FanLag:
    """Speed that approaches its setpoint as ``u(t) = sp + (u0 - sp) exp(-(t - t0) / tau_s)``.

    A new setpoint starts a new lag from the speed reached at that moment, so the speed is
    continuous across commands. Times are host nanoseconds; a time before the last command
    reads the speed of that command's moment.
    """

    def __init__(self, tau_s: float, t_ns: int = 0) -> None:
        if not (math.isfinite(tau_s) and tau_s > 0):
            raise ValueError(f'fan time constant must be > 0 s, got {tau_s!r}')
        self.tau_s = float(tau_s)
        self.setpoint = 0.0
        self._u0, self._t0 = 0.0, int(t_ns)

    def speed(self, t_ns: int) -> float:
        """The lagged speed at ``t_ns`` [m/s]."""
        dt = max(0, int(t_ns) - self._t0) / NS
        return self.setpoint + (self._u0 - self.setpoint) * math.exp(-dt / self.tau_s)

    def command(self, t_ns: int, setpoint_mps: float) -> None:
        """Aim at ``setpoint_mps`` from ``t_ns`` on."""
        self._u0, self._t0, self.setpoint = self.speed(t_ns), int(t_ns), float(setpoint_mps)
