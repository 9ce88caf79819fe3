"""The drift check of one trial: offsets after vs before, in N / N m and in coefficient units.

Offsets are six floats (Fx Fy Fz Tx Ty Tz, sensor axes). The coefficient thresholds use the
analysis's definitions (flap_common.coefficients): lift = Fx sin(a) + Fz cos(a),
pitch moment about the leading edge M_LE = -Ty - le_offset * Fz, divided by q S (and c) at the
trial's q = 0.5 rho U^2; a wind-off trial (U = 0) has no q, so only the N / N m limits apply.
A rig that carries the sensor's mounting (``sensor_rpy_rad``: roll, pitch, yaw of the sensor
axes in the body frame, R = Rz Ry Rx) has the drift rotated into the body frame first.
"""
from __future__ import annotations

import math
from typing import Any, Optional, Sequence

import numpy as np

from flap_analysis.wrench_input import block_stamps
from flap_common.coefficients import coefficients, dynamic_pressure
from flap_common.frames import wrench_to_body as to_body
from flap_common.rig import Rig

from flap_sweep.plan import DriftPolicy

DEFAULT_AIR_DENSITY_KGPM3 = 1.204     # dry air at 20 C, 1 atm, when no tunnel state says better


def offsets_of(data: Any) -> tuple[Optional[list[float]], Optional[int]]:
    """(offsets, stamp_ns) from a Tare/Offsets step's done data: a dict
    {'offsets': [6], 'stamp_ns': int}, a bare list of 6 floats, or None."""
    if data is None:
        return None, None
    if isinstance(data, dict):
        off = data.get('offsets')
        stamp = data.get('stamp_ns')
        return (list(map(float, off)) if off is not None else None,
                int(stamp) if stamp is not None else None)
    return list(map(float, data)), None


def drift_of(before: Sequence[float], after: Sequence[float]) -> tuple[float, float]:
    """Largest offset change of the forces [N] and of the torques [N m] (Fx Fy Fz Tx Ty Tz)."""
    d = [abs(float(a) - float(b)) for a, b in zip(after, before)]
    return max(d[:3]), max(d[3:6])


def coefficient_drift(before: Sequence[float], after: Sequence[float], pitch_rad: float,
                      q_pa: float, rig: Rig) -> tuple[float, float]:
    """(|delta C_M,LE|, |delta C_L|) of the offset change at dynamic pressure ``q_pa``."""
    d = [float(a) - float(b) for a, b in zip(after, before)]
    rpy = getattr(rig, 'sensor_rpy_rad', None)
    if rpy is not None and any(float(v) != 0.0 for v in rpy):
        d = to_body(d, rpy)
    c = coefficients(d[0], d[2], d[4], pitch_rad, q_pa, rig)
    return abs(c['cm_le']), abs(c['cl'])


def check(policy: DriftPolicy, before: Sequence[float], after: Sequence[float], pitch_rad: float,
          wind_speed_mps: float, rig: Rig, air_density_kgpm3: Optional[float] = None) -> dict:
    """Every drift figure of one trial and whether a threshold is exceeded (``why`` names it)."""
    df, dt = drift_of(before, after)
    out: dict = {'drift_force_n': df, 'drift_torque_nm': dt}
    why = []
    if df > policy.max_force_n:
        why.append(f'{df:.4g} N > {policy.max_force_n:g} N')
    if dt > policy.max_torque_nm:
        why.append(f'{dt:.4g} N m > {policy.max_torque_nm:g} N m')
    rho = air_density_kgpm3 if air_density_kgpm3 and math.isfinite(air_density_kgpm3) and air_density_kgpm3 > 0 \
        else DEFAULT_AIR_DENSITY_KGPM3
    if wind_speed_mps > 0:
        q = dynamic_pressure(rho, wind_speed_mps)
        dcm, dcl = coefficient_drift(before, after, pitch_rad, q, rig)
        out.update(drift_dcm=dcm, drift_dcl=dcl, drift_q_pa=q)
        if policy.max_dcm is not None and dcm > policy.max_dcm:
            why.append(f'dC_M {dcm:.4g} > {policy.max_dcm:g}')
        if policy.max_dcl is not None and dcl > policy.max_dcl:
            why.append(f'dC_L {dcl:.4g} > {policy.max_dcl:g}')
    elif policy.max_dcm is not None or policy.max_dcl is not None:
        out['drift_coefficients'] = 'not checked: wind off (U = 0), no dynamic pressure'
    out['drift_exceeded'] = bool(why)
    out['drift_why'] = '; '.join(why)
    return out


class OffsetCapture:
    """Mean of the F/T samples *stamped* in ``[start_ns, end_ns)`` (wind on, wings parked).

    Blocks arrive late and in lumps, and a block that arrives inside the interval carries samples
    taken before it (the rig may still have been settling then): what counts is when a sample was
    taken, on the host timeline the DAQ maps its device clock onto, never when its block arrived.
    No samples are kept, only sums.
    """

    def __init__(self, start_ns: int, end_ns: int) -> None:
        if end_ns <= start_ns:
            raise ValueError(f'offset capture: empty interval [{start_ns}, {end_ns}) ns')
        self.start_ns, self.end_ns = int(start_ns), int(end_ns)
        self.n = 0
        self.sums = [0.0] * 6
        self.first_ns: Optional[int] = None
        self.last_ns: Optional[int] = None
        self.rate_hz = 0.0
        self.newest_ns: Optional[int] = None     # the newest sample stamp seen, in the interval or not

    def add_block(self, stamp_ns: int, rate_hz: float, columns: Sequence[Sequence[float]]) -> None:
        """One WrenchBlock: first-sample stamp, rate and the six columns fx fy fz tx ty tz.

        Sample k is stamped ``stamp_ns + round(k * 1e9 / rate_hz)`` (the WrenchBlock rule)."""
        n = len(columns[0])
        if n == 0 or not rate_hz > 0:
            return
        stamps = block_stamps(stamp_ns, n, rate_hz)
        self.rate_hz = float(rate_hz)
        self.newest_ns = int(stamps[-1]) if self.newest_ns is None else max(self.newest_ns, int(stamps[-1]))
        k0 = int(np.searchsorted(stamps, self.start_ns, side='left'))
        k1 = int(np.searchsorted(stamps, self.end_ns, side='left'))
        if k1 <= k0:
            return
        for j in range(6):
            self.sums[j] += float(np.sum(np.asarray(columns[j][k0:k1], dtype=np.float64)))
        self.n += k1 - k0
        first, last = int(stamps[k0]), int(stamps[k1 - 1])
        self.first_ns = first if self.first_ns is None else min(self.first_ns, first)
        self.last_ns = last if self.last_ns is None else max(self.last_ns, last)

    @property
    def complete(self) -> bool:
        """A sample stamped at or after the end has arrived: the interval's samples are in."""
        return self.newest_ns is not None and self.newest_ns >= self.end_ns

    def expected(self) -> float:
        """Samples the interval holds at the blocks' rate (0 before any block)."""
        return (self.end_ns - self.start_ns) * 1e-9 * self.rate_hz

    def mean(self) -> list[float]:
        return [s / self.n for s in self.sums]

    def mid_ns(self) -> int:
        return (self.first_ns + self.last_ns) // 2
