"""Freestream speed reported by the tunnel's own program (``wind_source: speed``).

The lab read it from the tunnel's MATLAB program (``AFAM_Tunnel.Speed`` in ``run_trials.m``).
A bridge publishes it on ``/tunnel/measured_speed`` as ``geometry_msgs/Vector3Stamped``:
``vector.x`` the measured freestream speed [m/s] along the tunnel axis (downstream, >= 0),
``y``/``z`` 0 (ignored), ``header.stamp`` the instant it was measured, ``frame_id`` ``tunnel``.
A speed older than ``timeout_s`` (by arrival, so a bridge's clock offset cannot make it look
fresh) or none yet is stale: the speed is unknown (NaN) and ``fault`` says why.
"""
from __future__ import annotations

import math
from typing import Optional

from flap_common.topics import TUNNEL_MEASURED_SPEED

from flap_common.timeutil import NS

NEGATIVE_LIMIT_MPS = 0.2     # below minus this the bridge reports nonsense


class MeasuredSpeed:
    """Latest measured speed and its age (same interface as PitotWind)."""

    def __init__(self, timeout_s: float, topic: str = TUNNEL_MEASURED_SPEED) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f'wind_timeout_s must be > 0 s, got {timeout_s!r}')
        self.timeout_ns = int(timeout_s * NS)
        self.topic = topic
        self._u: Optional[tuple[int, float]] = None

    def on_speed(self, t_ns: int, u_mps: float) -> None:
        self._u = (int(t_ns), float(u_mps))

    def age_s(self, t_ns: int) -> float:
        return math.nan if self._u is None else (int(t_ns) - self._u[0]) / NS

    def speed(self, t_ns: int, rho_kgpm3: float) -> tuple[float, str]:
        """(U [m/s], fault): U is NaN and fault non-empty when there is no valid measurement."""
        if self._u is None:
            return math.nan, (f'no wind measurement yet: nothing on {self.topic} (the tunnel '
                              'program\'s bridge, docs/rig.md)')
        age = self.age_s(t_ns)
        if age * NS > self.timeout_ns:
            return math.nan, (f'wind measurement stale: last {self.topic} {age:.1f} s ago '
                              f'(wind_timeout_s = {self.timeout_ns / NS:g} s)')
        u = self._u[1]
        if not math.isfinite(u) or u < -NEGATIVE_LIMIT_MPS:
            return math.nan, f'wind measurement invalid: {self.topic} reads {u!r} m/s'
        return max(u, 0.0), ''
