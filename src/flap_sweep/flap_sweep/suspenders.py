"""Suspenders: the conditions that hold the sweep and make the rig safe until they clear.

Pure: the sweep node fills a ``RigSnapshot`` from its latest messages (ages in seconds, None
when nothing has arrived yet) and asks ``tripped`` for the reasons, each a sentence naming the
problem. An empty tuple means the sweep may go on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from flap_common.codes import WingMode
from flap_sweep.plan import Suspenders

MOTOR_FAULT = WingMode.FAULT
MOTOR_ESTOP = WingMode.ESTOP


@dataclass(frozen=True)
class RigSnapshot:
    ft_status_age_s: Optional[float] = None
    ft_ok: bool = True
    ft_saturated: bool = False
    ft_message: str = ''
    tunnel_age_s: Optional[float] = None
    wind_speed_mps: float = 0.0
    motor_age_s: Optional[float] = None
    motor_mode: int = 0
    motor_fault: str = ''
    wind_hold_mps: Optional[float] = None      # the wind the trial holds now, None = no check
    wingbeat_gap_s: Optional[float] = None     # while a flapping window is open: since the last wingbeat
    wingbeat_period_s: float = 0.0


def tripped(s: RigSnapshot, limits: Suspenders, state_stale_s: float = 2.0,
            wingbeat_timeout_periods: float = 3.0) -> tuple[str, ...]:
    """Every suspender tripped by ``s`` (empty: all clear)."""
    reasons: list[str] = []
    if s.ft_status_age_s is None or s.ft_status_age_s > limits.sensor_stale_s:
        age = 'never' if s.ft_status_age_s is None else f'{s.ft_status_age_s:.1f} s ago'
        reasons.append(f'sensor stale: last /ft/status {age}')
    elif not s.ft_ok:
        reasons.append(f'sensor stale: the DAQ reports a fault ({s.ft_message or "no message"})')
    if s.ft_saturated:
        reasons.append('sensor saturated: an axis is above its saturation fraction')
    if s.motor_age_s is None or s.motor_age_s > state_stale_s:
        reasons.append('motor state stale: no /motor/state')
    elif s.motor_mode in (MOTOR_FAULT, MOTOR_ESTOP):
        name = 'FAULT' if s.motor_mode == MOTOR_FAULT else 'ESTOP'
        reasons.append(f'motor {name}: {s.motor_fault or "no reason given"} (clear it with /motor/reset)')
    if s.wind_hold_mps is not None:
        if s.tunnel_age_s is None or s.tunnel_age_s > state_stale_s:
            reasons.append('wind out of band: no /tunnel/state')
        elif not math.isfinite(s.wind_speed_mps):
            reasons.append('wind out of band: the tunnel reports no valid wind speed (a stale '
                           'measurement or a fan fault: see /tunnel/state fault, /diagnostics)')
        elif abs(s.wind_speed_mps - s.wind_hold_mps) > limits.wind_band_mps:
            reasons.append(f'wind out of band: {s.wind_speed_mps:.2f} m/s vs the trial\'s '
                           f'{s.wind_hold_mps:.2f} m/s (band {limits.wind_band_mps:g} m/s)')
    if s.wingbeat_gap_s is not None and s.wingbeat_period_s > 0:
        if s.wingbeat_gap_s > max(1.0, wingbeat_timeout_periods * s.wingbeat_period_s):
            reasons.append(f'wingbeats stopped: none for {s.wingbeat_gap_s:.1f} s while recording')
    return tuple(reasons)
