"""Wing kinematics shared by the motor sim and the DAQ sim.

Phase convention: phase 0 is the top of the stroke (theta = +theta_m); the phase advances
2 pi per wingbeat (one crank revolution). ``sinusoid`` is the paper's model
theta = theta_m cos(phase); ``fourbar`` is the robot's crank-rocker linkage (close to, but not
exactly, a cosine: the paper's SI figure "true vs sinusoidal kinematics").

The four-bar linkage (lengths in mm; only their ratios matter):

    crank   a = 8.0   gearbox output shaft -> crank pin, turns at constant speed
    coupler b = 60.0  crank pin -> wing lever pin
    rocker  c = 16.5  wing lever, fixed to the wing at the flapping axis
    ground  d         crank axis -> flapping axis, solved so that the rocker swings exactly
                      60 deg (theta_m = 30 deg): d = FOURBAR_LINKS_MM['ground']

With these lengths (ground about 58.2) theta(phase) differs from 30 deg cos(phase) by at most
about 6 deg (near midstroke), and the bottom of the stroke comes at phase = 183.9 deg
(FOURBAR_BOTTOM_PHASE): the downstroke lasts 4.4 % longer than the upstroke
(FOURBAR_TIME_RATIO = 1.044), like the CAD curve in the paper's SI. For another amplitude the
rocker angle is scaled linearly so that theta spans exactly [-theta_m, +theta_m].
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

TWO_PI = 2.0 * math.pi
KINEMATICS = ('sinusoid', 'fourbar')

_A, _B, _C = 8.0, 60.0, 16.5       # crank, coupler, rocker [mm]
_DESIGN_SWING = math.radians(60.0)  # rocker swing top to bottom


def extrapolate_phase(phase0: float, f0: float, fdot: float, dt):
    """Phase after ``dt`` seconds from phase0 at frequency f0 with constant rate fdot [Hz/s].

    ``dt`` may be an array. Exact for the motor sim's piecewise-constant-acceleration ramps.
    """
    return phase0 + TWO_PI * (f0 * dt + 0.5 * fdot * np.square(dt))


def extrapolate_ramp(phase0: float, f0: float, fdot: float, dt, f_target: Optional[float] = None):
    """(phase, frequency, rate) after ``dt`` seconds (array) of a ramp that stops at ``f_target``.

    As ``extrapolate_phase`` until the ramp reaches ``f_target``, then constant frequency: exact
    for the motor's ramp-then-hold, however old the state extrapolated from (a WingState that
    arrives late under CPU load must not carry the ramp past its setpoint).
    """
    dt = np.asarray(dt, dtype=np.float64)
    phase = extrapolate_phase(phase0, f0, fdot, dt)
    freq = f0 + fdot * dt
    rate = np.full(dt.shape, float(fdot))
    if f_target is None or fdot == 0.0 or not math.isfinite(f_target):
        return phase, freq, rate
    t_end = (f_target - f0) / fdot
    if t_end < 0.0:                        # the rate points away from the target: no cap
        return phase, freq, rate
    after = dt >= t_end
    if np.any(after):
        at_end = extrapolate_phase(phase0, f0, fdot, t_end)
        phase = np.where(after, at_end + TWO_PI * f_target * (dt - t_end), phase)
        freq = np.where(after, f_target, freq)
        rate = np.where(after, 0.0, rate)
    return phase, freq, rate


def theta_sinusoid(phase, amplitude_rad: float):
    """theta = theta_m cos(phase)."""
    return amplitude_rad * np.cos(phase)


def theta_of_phase(phase, amplitude_rad: float, kinematics: str = 'sinusoid'):
    """Wing angle [rad] at ``phase`` for the named kinematics model."""
    if kinematics == 'sinusoid':
        return theta_sinusoid(phase, amplitude_rad)
    if kinematics == 'fourbar':
        return theta_fourbar(phase, amplitude_rad)
    raise ValueError(f'unknown kinematics {kinematics!r}; use one of {KINEMATICS}')


# ---- four-bar crank-rocker -------------------------------------------------------------------

def _rocker_angle_at_pin_distance(dist: float, d: float) -> float:
    """Rocker angle when the rocker pin is ``dist`` from the crank axis (pin above the axis)."""
    x = (dist * dist - _C * _C + d * d) / (2.0 * d)
    y = math.sqrt(max(dist * dist - x * x, 0.0))
    return math.atan2(y, x - d)


def _swing(d: float) -> float:
    """Rocker swing between the extended (b + a) and folded (b - a) dead points."""
    return abs(_rocker_angle_at_pin_distance(_B + _A, d) - _rocker_angle_at_pin_distance(_B - _A, d))


def _solve_ground() -> float:
    """Ground length giving the design swing: first crossing on a scan of valid lengths, bisected."""
    lo_valid = max(abs(_B + _A - _C), abs(_B - _A - _C)) + 1e-6
    hi_valid = _B - _A + _C - 1e-6
    grid = np.linspace(lo_valid, hi_valid, 401)
    err = [_swing(float(d)) - _DESIGN_SWING for d in grid]
    for i in range(len(grid) - 1):
        if (err[i] > 0) != (err[i + 1] > 0):
            lo, hi, e_lo = float(grid[i]), float(grid[i + 1]), err[i]
            break
    else:
        raise RuntimeError('four-bar: no ground length gives the design swing')
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        e_mid = _swing(mid) - _DESIGN_SWING
        if (e_mid > 0) == (e_lo > 0):
            lo, e_lo = mid, e_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


_D = _solve_ground()
FOURBAR_LINKS_MM = {'crank': _A, 'coupler': _B, 'rocker': _C, 'ground': _D}


def _rocker_angle(crank_angle):
    """Rocker angle [rad] for crank angle(s) [rad], open configuration.

    Measured at the flapping axis from the line towards the crank axis; no wrap-around since
    the crank is shorter than the ground link.
    """
    px = _A * np.cos(crank_angle)
    py = _A * np.sin(crank_angle)
    ex, ey = _D - px, py                 # crank pin relative to the flapping axis, mirrored
    e = np.hypot(ex, ey)
    cos_gamma = np.clip((_C * _C + e * e - _B * _B) / (2.0 * _C * e), -1.0, 1.0)
    return np.arctan2(ey, ex) + np.arccos(cos_gamma)


def _dead_points() -> tuple[float, float, float, float]:
    """(crank angle at top, rocker angle at top, crank angle at bottom, rocker angle at bottom)."""
    grid = np.linspace(0.0, TWO_PI, 20001)
    psi = _rocker_angle(grid)
    out = []
    for k in (int(np.argmax(psi)), int(np.argmin(psi))):
        lo, hi = grid[k] - 1e-3, grid[k] + 1e-3   # refine by golden-section search
        sign = 1.0 if k == int(np.argmax(psi)) else -1.0
        for _ in range(80):
            m1, m2 = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
            if sign * float(_rocker_angle(m1)) > sign * float(_rocker_angle(m2)):
                hi = m2
            else:
                lo = m1
        phi = 0.5 * (lo + hi)
        out += [phi, float(_rocker_angle(phi))]
    return out[0], out[1], out[2], out[3]


_PHI_TOP, _PSI_TOP, _PHI_BOT, _PSI_BOT = _dead_points()
# The crank turns so that the rocker leaves the top going down; phase 0 = top of stroke.
_DIRECTION = 1.0 if float(_rocker_angle(_PHI_TOP + 1e-3)) < _PSI_TOP else -1.0
FOURBAR_BOTTOM_PHASE = ((_PHI_BOT - _PHI_TOP) * _DIRECTION) % TWO_PI
FOURBAR_TIME_RATIO = FOURBAR_BOTTOM_PHASE / (TWO_PI - FOURBAR_BOTTOM_PHASE)


def theta_fourbar(phase, amplitude_rad: float):
    """Wing angle [rad] of the crank-rocker linkage at crank phase ``phase`` (0 = top).

    theta(0) = +theta_m, min theta = -theta_m at FOURBAR_BOTTOM_PHASE (a little after pi).
    """
    psi = _rocker_angle(_PHI_TOP + _DIRECTION * np.asarray(phase, dtype=float))
    unit = 2.0 * (psi - _PSI_BOT) / (_PSI_TOP - _PSI_BOT) - 1.0
    return amplitude_rad * unit


def midstroke_phases(kinematics: str = 'sinusoid') -> tuple[float, float]:
    """Phases in [0, 2 pi) where theta = 0 (downstroke, upstroke): where the wings park."""
    if kinematics == 'sinusoid':
        return (0.5 * math.pi, 1.5 * math.pi)
    if kinematics != 'fourbar':
        raise ValueError(f'unknown kinematics {kinematics!r}; use one of {KINEMATICS}')
    out = []
    for lo, hi in ((0.0, FOURBAR_BOTTOM_PHASE), (FOURBAR_BOTTOM_PHASE, TWO_PI)):
        f_lo = float(theta_fourbar(lo, 1.0))
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            f_mid = float(theta_fourbar(mid, 1.0))
            if (f_mid > 0) == (f_lo > 0):
                lo, f_lo = mid, f_mid
            else:
                hi = mid
        out.append(0.5 * (lo + hi))
    return out[0], out[1]
