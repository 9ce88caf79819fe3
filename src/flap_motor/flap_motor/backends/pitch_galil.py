"""Pitch arm on a Galil servo axis in position mode (``galil`` pitch backend).

A servo axis has an encoder, so ``TP`` is the measured angle. Same command rules as the
wingbeat axis: ``SH`` and ``PA`` only at rest, a new target during a move first stops it
(``ST``) and begins once the axis stands still (``_BG == 0`` and ``_TD``-free: a servo has no
step smoothing).
"""
from __future__ import annotations

import math
from typing import Optional

from flap_motor.backends.galil_client import GalilClient
from flap_motor.backends.galil_codes import limit_text
from flap_motor.ramp import NS


class GalilPitchAxis:
    """Body pitch on a Galil axis (PA/SP/BG, TP read back)."""

    simulated = False
    hold = ''

    def __init__(self, client: GalilClient, axis: str, counts_per_rad: float, zero_counts: float,
                 rate_radps: float, settle_s: float, t_ns: int) -> None:
        if not (counts_per_rad != 0 and math.isfinite(counts_per_rad)):
            raise ValueError(f'pitch counts per radian must be non-zero, got {counts_per_rad!r}')
        self.client, self.axis = client, axis
        self.cpr, self.zero = float(counts_per_rad), float(zero_counts)
        self.rate, self.settle_ns = rate_radps, int(round(settle_s * NS))
        tp, bg, _ts = self._read()
        if bg:
            raise RuntimeError(f'the pitch axis {axis} is moving at start-up; wait and restart')
        self.client.command(f'SH{axis}')
        self._pos = (tp - self.zero) / self.cpr
        self.setpoint = self._pos
        self._pending: Optional[float] = None
        self._moving = False
        self._arrived_ns: Optional[int] = int(t_ns) - self.settle_ns

    def _read(self) -> tuple[float, bool, int]:
        ax = self.axis
        tp, bg, ts = self.client.query_floats(f'MG _TP{ax},_BG{ax},_TS{ax}', 3)
        return tp, bg != 0, int(ts)

    def command(self, t_ns: int, pitch_rad: float) -> None:
        self.setpoint, self._arrived_ns = pitch_rad, None
        _tp, bg, _ts = self._read()
        if self._moving or bg:
            self.client.command(f'ST{self.axis}')
            self._pending, self._moving = pitch_rad, False
        else:
            self._begin(pitch_rad)

    def _begin(self, pitch_rad: float) -> None:
        ax = self.axis
        self.client.command(f'SP{ax}={max(1, int(round(abs(self.rate * self.cpr))))}')
        self.client.command(f'PA{ax}={int(round(self.zero + pitch_rad * self.cpr))}')
        self.client.command(f'BG{ax}')
        self._pending, self._moving = None, True

    def update(self, t_ns: int) -> str:
        tp, bg, ts = self._read()
        self._pos = (tp - self.zero) / self.cpr
        if self._pending is not None and not bg:
            self._begin(self._pending)
        elif self._moving and not bg:
            self._moving, self._arrived_ns = False, int(t_ns)
        limit = limit_text(ts)
        return f'pitch axis {self.axis}: {limit}' if limit else ''

    def position(self, t_ns: int) -> float:
        return self._pos

    def settled(self, t_ns: int) -> bool:
        return self._arrived_ns is not None and t_ns >= self._arrived_ns + self.settle_ns
