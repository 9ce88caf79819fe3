"""Wing kinematics shared by the motor sim and the DAQ sim.

Phase convention: phase 0 is the top of the stroke (theta = +theta_m); the phase advances
2 pi per wingbeat. ``sinusoid`` is the paper's model theta = theta_m cos(phase); ``fourbar``
is the robot's crank-rocker linkage (close to, but not exactly, a cosine).
"""
from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi
KINEMATICS = ('sinusoid', 'fourbar')


def extrapolate_phase(phase0: float, f0: float, fdot: float, dt):
    """Phase after ``dt`` seconds from phase0 at frequency f0 with constant rate fdot [Hz/s].

    ``dt`` may be an array. Exact for the motor sim's piecewise-constant-acceleration ramps.
    """
    return phase0 + TWO_PI * (f0 * dt + 0.5 * fdot * np.square(dt))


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


def theta_fourbar(phase, amplitude_rad: float):
    """Four-bar linkage wing angle (implemented by the motor package; placeholder = sinusoid)."""
    return theta_sinusoid(phase, amplitude_rad)
