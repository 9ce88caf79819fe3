"""Pitch arm on a Galil servo axis in position mode (``galil`` pitch backend).

A servo axis has an encoder, so ``TP`` is the measured angle. Same command rules as the
wingbeat axis: ``SH`` and ``PA`` only at rest, a new target during a move first stops it
(``ST``) and begins once the axis stands still (``_BG == 0`` and ``_TD``-free: a servo has no
step smoothing). Arrival is not ``_BG`` clearing: the move is complete when the axis stands with
``TP`` within ``tolerance_rad`` of the target and ``SC`` is not an error stop (limit, abort,
off-on-error, amplifier); otherwise the stop is a fault naming the angle and the stop code.
"""
from __future__ import annotations

import math
from typing import Optional

from flap_motor.backends.base import no_confirmation
from flap_motor.backends.galil_client import GalilClient
from flap_motor.backends.galil_codes import SC_FAULT, limit_text, sc_text
from flap_motor.ramp import NS


class GalilPitchAxis:
    """Body pitch on a Galil axis (PA/SP/BG, TP read back)."""

    simulated = False
    hold = ''
    prompts: list[str] = []       # never any: the controller moves the arm

    def __init__(self, client: GalilClient, axis: str, counts_per_rad: float, zero_counts: float,
                 rate_radps: float, settle_s: float, t_ns: int,
                 tolerance_rad: float = math.radians(0.05)) -> None:
        if not (counts_per_rad != 0 and math.isfinite(counts_per_rad)):
            raise ValueError(f'pitch counts per radian must be non-zero, got {counts_per_rad!r}')
        self.client, self.axis = client, axis
        self.cpr, self.zero = float(counts_per_rad), float(zero_counts)
        self.rate, self.settle_ns = rate_radps, int(round(settle_s * NS))
        self.tolerance = float(tolerance_rad)
        tp, bg, _ts, _sc = self._read()
        if bg:
            raise RuntimeError(f'the pitch axis {axis} is moving at start-up; wait and restart')
        self.client.command(f'SH{axis}')
        self._pos = (tp - self.zero) / self.cpr
        self.setpoint = self._pos
        self._pending: Optional[float] = None
        self._moving = False
        self._arrived_ns: Optional[int] = int(t_ns) - self.settle_ns

    def _read(self) -> tuple[float, bool, int, int]:
        ax = self.axis
        tp, bg, ts, sc = self.client.query_floats(f'MG _TP{ax},_BG{ax},_TS{ax},_SC{ax}', 4)
        return tp, bg != 0, int(ts), int(sc)

    def command(self, t_ns: int, pitch_rad: float) -> None:
        self.setpoint, self._arrived_ns = pitch_rad, None
        _tp, bg, _ts, _sc = self._read()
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
        tp, bg, ts, sc = self._read()
        self._pos = (tp - self.zero) / self.cpr
        fault = ''
        if self._pending is not None and not bg:
            self._begin(self._pending)
        elif self._moving and not bg:
            self._moving = False
            off = abs(self._pos - self.setpoint)
            if sc in SC_FAULT or off > self.tolerance:
                fault = (f'pitch axis {self.axis}: the move to {math.degrees(self.setpoint):.3f} '
                         f'deg stopped at {math.degrees(self._pos):.3f} deg ({math.degrees(off):.3f} '
                         f'deg off, tolerance {math.degrees(self.tolerance):.3f} deg), '
                         f'{sc_text(sc)}')
            else:
                self._arrived_ns = int(t_ns)
        limit = limit_text(ts)
        if limit:
            fault = fault or f'pitch axis {self.axis}: {limit}'
        return fault

    def position(self, t_ns: int) -> float:
        return self._pos

    def confirm(self, t_ns: int) -> str:
        raise RuntimeError(no_confirmation('galil'))

    def close(self) -> None:
        pass                      # the client belongs to the wingbeat motor, which closes it

    def settled(self, t_ns: int) -> bool:
        return self._arrived_ns is not None and t_ns >= self._arrived_ns + self.settle_ns
