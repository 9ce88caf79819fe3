"""Air density from the tunnel's temperature and static pressure sensors, else from parameters.

``AirState`` keeps the latest sensor readings; a reading older than ``timeout_s`` (or out of a
plausible range) is not used and the parameter value stands in. ``source`` says which:
``measured`` (both sensors), ``parameters`` (neither), ``measured_temperature`` or
``measured_pressure`` (one of them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from flap_motor.tunnel import air_density

from flap_common.timeutil import NS

CELSIUS_ZERO_K = 273.15
T_RANGE_K = (200.0, 350.0)
P_RANGE_PA = (50_000.0, 120_000.0)


@dataclass(frozen=True)
class Air:
    density_kgpm3: float
    temperature_k: float
    pressure_pa: float
    source: str


class AirState:
    """Latest temperature/pressure readings with a fallback to the configured values."""

    def __init__(self, temperature_k: float, pressure_pa: float, timeout_s: float) -> None:
        air_density(temperature_k, pressure_pa)   # refuses nonsense parameters
        self.param_t, self.param_p = float(temperature_k), float(pressure_pa)
        self.timeout_ns = int(timeout_s * NS)
        self._t: Optional[tuple[int, float]] = None
        self._p: Optional[tuple[int, float]] = None

    def on_temperature_celsius(self, t_ns: int, celsius: float) -> Optional[str]:
        """A sensor_msgs/Temperature reading (degC). Returns a complaint if it is unusable."""
        k = float(celsius) + CELSIUS_ZERO_K
        if not (math.isfinite(k) and T_RANGE_K[0] <= k <= T_RANGE_K[1]):
            return (f'/tunnel/temperature {celsius!r} degC ignored: outside {T_RANGE_K[0] - CELSIUS_ZERO_K:g}'
                    f'..{T_RANGE_K[1] - CELSIUS_ZERO_K:g} degC (sensor_msgs/Temperature is in degC)')
        self._t = (int(t_ns), k)
        return None

    def on_pressure_pa(self, t_ns: int, pa: float) -> Optional[str]:
        """A sensor_msgs/FluidPressure static pressure (Pa). Returns a complaint if unusable."""
        p = float(pa)
        if not (math.isfinite(p) and P_RANGE_PA[0] <= p <= P_RANGE_PA[1]):
            return (f'/tunnel/static_pressure {pa!r} Pa ignored: outside {P_RANGE_PA[0]:g}..'
                    f'{P_RANGE_PA[1]:g} Pa (absolute static pressure in pascal)')
        self._p = (int(t_ns), p)
        return None

    def _fresh(self, reading: Optional[tuple[int, float]], t_ns: int) -> Optional[float]:
        if reading is None or int(t_ns) - reading[0] > self.timeout_ns:
            return None
        return reading[1]

    def read(self, t_ns: int) -> Air:
        t, p = self._fresh(self._t, t_ns), self._fresh(self._p, t_ns)
        source = {(True, True): 'measured', (False, False): 'parameters',
                  (True, False): 'measured_temperature', (False, True): 'measured_pressure'}[
                      (t is not None, p is not None)]
        t = self.param_t if t is None else t
        p = self.param_p if p is None else p
        return Air(air_density(t, p), t, p, source)

    def stale_sensors(self, t_ns: int) -> list[str]:
        """Sensors that did publish but have gone quiet (the parameter stands in for them)."""
        out = []
        if self._t is not None and self._fresh(self._t, t_ns) is None:
            out.append('/tunnel/temperature')
        if self._p is not None and self._fresh(self._p, t_ns) is None:
            out.append('/tunnel/static_pressure')
        return out
