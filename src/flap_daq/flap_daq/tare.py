"""Taring: average wind-off samples into offsets, and the rules that refuse a tare."""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Optional

import numpy as np

from flap_common.codes import WingMode


@dataclass(frozen=True)
class MotorSnapshot:
    """What the tare rules need to know about the wingbeat motor."""

    mode: int               # flap_msgs/WingState mode (0 = IDLE)
    frequency_hz: float
    mode_name: str = ''


IDLE = WingMode.IDLE
WIND_OFF_MPS = 0.2      # a measured speed at or below this is wind off (pitot noise, fan creep)


@dataclass(frozen=True)
class TunnelSnapshot:
    """The latest /tunnel/state the DAQ heard."""

    setpoint_mps: float
    measured_mps: float
    source: str             # wind_speed_source ('pitot': our own, not yet zeroed, pitot)
    age_s: float            # how long ago it arrived

    @property
    def wind_on(self) -> bool:
        """Commanded on, or measured on by something other than our own pitot."""
        return self.setpoint_mps > 0 or (math.isfinite(self.measured_mps)
                                         and self.measured_mps > WIND_OFF_MPS and self.source != 'pitot')


def wind_refusal(tunnel: Optional[TunnelSnapshot]) -> Optional[str]:
    """Why a tare must not happen with the tunnel's latest state, or None (also: no tunnel heard).

    A tare is taken wind off. The latest state counts even when it is old: a tunnel_node that
    died with the fan running left the wind on as far as anyone knows."""
    if tunnel is None or not tunnel.wind_on:
        return None
    return (f'refused: the latest /tunnel/state ({tunnel.age_s:.1f} s old) says the wind is on '
            f'(setpoint {tunnel.setpoint_mps:g} m/s, measured {tunnel.measured_mps:.2f} m/s); a tare '
            'is taken wind off: stop the fan, or wait until /tunnel/state says it has stopped')


def tare_refusal(motor: Optional[MotorSnapshot], saturated: bool) -> Optional[str]:
    """Why a tare must not happen now, or None if it may.

    Refused while the wings flap (motor not IDLE or frequency > 0) and while any axis is
    saturated (the offsets would be wrong and the sensor may be overloaded).
    """
    if saturated:
        return ('refused: the sensor is saturated (an axis is above saturation_fraction of its '
                'rated range); unload the sensor before taring')
    if motor is not None and (motor.mode != IDLE or abs(motor.frequency_hz) > 0.0):
        return (f'refused: the wings are flapping (motor mode {motor.mode_name or motor.mode}, '
                f'frequency {motor.frequency_hz:.3f} Hz); stop the wingbeat motor before taring')
    return None


class TareCollector:
    """Collects the next ``n`` raw samples stamped at or after ``not_before_ns`` (thread-safe).

    Only settled data counts: samples taken before the tare was asked for (or before the settle
    stamp the caller gives) are skipped, however recently they arrived.
    """

    def __init__(self, n: int, not_before_ns: int = 0) -> None:
        if n < 1:
            raise ValueError('tare needs at least one sample')
        self.n = int(n)
        self.not_before_ns = int(not_before_ns)
        self._sum = np.zeros(6)
        self._sumsq = np.zeros(6)
        self._count = 0
        self.skipped = 0
        self.first_ns: Optional[int] = None
        self._done = threading.Event()
        self._lock = threading.Lock()

    def feed(self, raw: np.ndarray, stamps_ns: Optional[np.ndarray] = None) -> None:
        with self._lock:
            if self._done.is_set():
                return
            if stamps_ns is not None:
                start = int(np.searchsorted(stamps_ns, self.not_before_ns, side='left'))
                self.skipped += start
                raw, stamps_ns = raw[start:], stamps_ns[start:]
                if self.first_ns is None and len(stamps_ns):
                    self.first_ns = int(stamps_ns[0])
            take = raw[: self.n - self._count]
            self._sum += take.sum(axis=0)
            self._sumsq += np.square(take).sum(axis=0)
            self._count += take.shape[0]
            if self._count >= self.n:
                self._done.set()

    def wait(self, timeout_s: float) -> bool:
        return self._done.wait(timeout_s)

    @property
    def count(self) -> int:
        return self._count

    def offsets(self) -> np.ndarray:
        with self._lock:
            if self._count == 0:
                raise RuntimeError('no samples collected')
            return self._sum / self._count

    def std(self) -> np.ndarray:
        """Per-axis standard deviation of the collected samples."""
        with self._lock:
            mean = self._sum / max(self._count, 1)
            return np.sqrt(np.maximum(self._sumsq / max(self._count, 1) - mean * mean, 0.0))


AXES = ('Fx', 'Fy', 'Fz', 'Tx', 'Ty', 'Tz')


def unsteady_refusal(std: np.ndarray, rated_max: np.ndarray, limit_fraction: float = 0.005) -> Optional[str]:
    """Refuse offsets taken from a load that was not steady (wings moving, rig vibrating).

    An axis whose spread over the tare window exceeds ``limit_fraction`` of its rated range
    (0.5 % of 65 N = 0.33 N on a Gamma; sensor noise is ~50x smaller) fails the tare.
    """
    bad = [f'{AXES[i]} (std {std[i]:.4g})' for i in range(6)
           if np.isfinite(rated_max[i]) and std[i] > limit_fraction * rated_max[i]]
    if bad:
        return ('refused: the load was not steady while taring (' + ', '.join(bad) +
                '); the wings or the rig were moving: stop them and tare again')
    return None
