"""Wind tunnel backends: ``sim`` (fan with first-order spin-up) and ``manual`` (an operator
sets the fan by hand and confirms), plus air density from temperature and pressure."""
from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Protocol

from flap_common.fan_lag import FanLag
from flap_common.wind_unsteadiness import WindUnsteadiness

R_DRY_AIR = 287.05   # specific gas constant of dry air [J/(kg K)]


def air_density(temperature_k: float, pressure_pa: float) -> float:
    """Ideal-gas density of dry air rho = p / (R T) [kg/m^3]."""
    if not (math.isfinite(temperature_k) and temperature_k > 0):
        raise ValueError(f'air temperature must be > 0 K, got {temperature_k!r} (give kelvin)')
    if not (math.isfinite(pressure_pa) and pressure_pa > 0):
        raise ValueError(f'air pressure must be > 0 Pa, got {pressure_pa!r} (give pascal)')
    return pressure_pa / (R_DRY_AIR * temperature_k)


@dataclass(frozen=True)
class TunnelReading:
    wind_speed_mps: float
    setpoint_mps: float
    at_setpoint: bool
    waiting_for_operator: bool = False


class TunnelFan(Protocol):
    """A fan commanded in m/s (sim, manual); the ABB drive is ``AbbFan`` (rpm through a fan
    calibration). Every such fan has every member; the controller never probes for one."""

    setpoint: float
    pending: bool           # a command waits for the operator's confirmation (manual only)

    def command(self, t_ns: int, wind_speed_mps: float) -> None: ...

    def read(self, t_ns: int) -> TunnelReading: ...

    def confirm(self, t_ns: int) -> str:
        """The operator confirms the fan is at the setpoint (manual); the sim raises RuntimeError."""


class SimTunnel:
    """Fan speed follows the setpoint as a first-order lag with time constant ``tau_s``, and
    the flow wanders about it as a real tunnel's does.

    ``unsteadiness`` scales the lag by the slow wander of the mean speed
    (flap_common.wind_unsteadiness); ``noise_fraction`` is the rms of the measurement noise of
    each reading (white, relative, drawn from ``seed``). ``speed`` is the air itself, ``read``
    what the tunnel's instrument reports. ``at_setpoint`` as a fan drive reports it (the ABB's
    "actual = reference"): the fan's own speed, the lag, is within ``band_mps`` of the setpoint.
    The air's wander and the instrument's noise do not clear it, so a fast tunnel is not kept
    waiting on a gust; the wind each trial had is the measured one in its window.
    """

    pending = False         # never waits for an operator

    def __init__(self, t_ns: int, tau_s: float, band_mps: float,
                 unsteadiness: WindUnsteadiness = WindUnsteadiness(), noise_fraction: float = 0.0,
                 seed: int = 0) -> None:
        if not (tau_s > 0 and math.isfinite(tau_s)):
            raise ValueError(f'tunnel time constant must be > 0 s, got {tau_s!r}')
        if not (band_mps > 0 and math.isfinite(band_mps)):
            raise ValueError(f'tunnel at-setpoint band must be > 0 m/s, got {band_mps!r}')
        if not (math.isfinite(noise_fraction) and 0.0 <= noise_fraction < 0.1):
            raise ValueError(f'tunnel measurement noise must be a fraction in [0, 0.1), got {noise_fraction!r}')
        self.tau_s, self.band = tau_s, band_mps
        self.unsteadiness, self.noise_fraction = unsteadiness, noise_fraction
        self._rng = random.Random(seed)
        self._fan = FanLag(tau_s, t_ns)

    @property
    def setpoint(self) -> float:
        return self._fan.setpoint

    def speed(self, t_ns: int) -> float:
        return self._fan.speed(t_ns) * self.unsteadiness.factor(t_ns)

    def command(self, t_ns: int, wind_speed_mps: float) -> None:
        self._fan.command(t_ns, wind_speed_mps)

    def read(self, t_ns: int) -> TunnelReading:
        u = self.speed(t_ns)
        if self.noise_fraction:
            u = max(0.0, u * (1.0 + self.noise_fraction * self._rng.gauss(0.0, 1.0)))
        return TunnelReading(u, self.setpoint, abs(self._fan.speed(t_ns) - self.setpoint) <= self.band)

    def confirm(self, t_ns: int) -> str:
        raise RuntimeError('the sim tunnel needs no confirmation (backend is sim)')


class ManualTunnel:
    """The operator sets the fan; the new speed counts only after ``confirm``.

    Until then the reported speed is the last confirmed one and at_setpoint is false.
    """

    def __init__(self) -> None:
        self.setpoint = 0.0
        self._confirmed = 0.0
        self.pending = False

    def command(self, t_ns: int, wind_speed_mps: float) -> None:
        self.setpoint = wind_speed_mps
        self.pending = wind_speed_mps != self._confirmed

    def prompt(self) -> str:
        return (f'OPERATOR: set the tunnel fan to {self.setpoint:.2f} m/s, wait until the flow '
                'is steady, then call /tunnel/confirm (std_srvs/Trigger)')

    def confirm(self, t_ns: int) -> str:
        if not self.pending:
            return f'nothing to confirm: tunnel already at {self._confirmed:.2f} m/s'
        self._confirmed, self.pending = self.setpoint, False
        return f'confirmed: tunnel at {self._confirmed:.2f} m/s'

    def read(self, t_ns: int) -> TunnelReading:
        return TunnelReading(self._confirmed, self.setpoint, not self.pending, self.pending)
