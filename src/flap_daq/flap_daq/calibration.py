"""ATI ``.cal`` calibration files: the 6x6 ``UserAxis`` matrix, units converted to SI.

A ``.cal`` file (XML) maps the six gauge voltages to Fx Fy Fz Tx Ty Tz:
``wrench = matrix @ volts``. Each ``UserAxis`` element holds one row and the axis' rated
``max``. Force units N, lbf, kgf; torque units N-m, N-mm, lbf-in, lbf-ft, kgf-cm are converted
so that the matrix yields N and N m.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

AXES = ('Fx', 'Fy', 'Fz', 'Tx', 'Ty', 'Tz')

FORCE_TO_N = {'N': 1.0, 'lbf': 4.4482216152605, 'kgf': 9.80665, 'kN': 1000.0, 'mN': 1e-3}
TORQUE_TO_NM = {
    'N-m': 1.0, 'Nm': 1.0, 'N-mm': 1e-3, 'Nmm': 1e-3, 'lbf-in': 0.112984829027617,
    'lbf-ft': 1.3558179483314, 'kgf-cm': 0.0980665, 'kN-m': 1000.0, 'mN-m': 1e-3}


class CalibrationError(ValueError):
    """A .cal file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class Calibration:
    """A sensor calibration in SI: ``wrench [N, N m] = matrix @ volts``."""

    serial: str
    body_style: str
    matrix: np.ndarray          # (6, 6): rows Fx..Tz, columns gauges G0..G5, SI per volt
    rated_max: np.ndarray       # (6,): rated range per axis, SI
    force_units: str            # as written in the file
    torque_units: str
    output_range_v: float       # gauge voltage span (e.g. 10 for +-10 V)

    def volts_to_wrench(self, volts: np.ndarray) -> np.ndarray:
        """(n, 6) gauge volts -> (n, 6) wrench in N and N m."""
        volts = np.asarray(volts, dtype=np.float64)
        if volts.ndim != 2 or volts.shape[1] != 6:
            raise ValueError(f'volts must have shape (n, 6), got {volts.shape}')
        return volts @ self.matrix.T

    def wrench_to_volts(self, wrench: np.ndarray) -> np.ndarray:
        """Inverse of ``volts_to_wrench`` (for simulators and tests)."""
        return np.linalg.solve(self.matrix, np.asarray(wrench, dtype=np.float64).T).T


def _floats(text: str, what: str, path: str) -> list[float]:
    try:
        values = [float(v) for v in text.split()]
    except ValueError as exc:
        raise CalibrationError(f'{path}: {what} has a non-numeric value ({exc})') from exc
    if not all(math.isfinite(v) for v in values):
        raise CalibrationError(f'{path}: {what} has a non-finite value')
    return values


def load_calibration(path: str | Path) -> Calibration:
    """Parse an ATI ``.cal`` file; raises CalibrationError naming what is wrong."""
    path = str(path)
    if not Path(path).is_file():
        raise CalibrationError(f'{path}: calibration file not found; set cal_file to the '
                               'sensor\'s ATI .cal file')
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise CalibrationError(f'{path}: not a valid ATI .cal XML file ({exc})') from exc
    if root.tag != 'FTSensor':
        raise CalibrationError(f'{path}: root element is <{root.tag}>, expected <FTSensor>')
    cal = root.find('Calibration')
    if cal is None:
        raise CalibrationError(f'{path}: no <Calibration> element')
    force_units = cal.get('ForceUnits', '')
    torque_units = cal.get('TorqueUnits', '')
    if force_units not in FORCE_TO_N:
        raise CalibrationError(f'{path}: unsupported ForceUnits {force_units!r}; '
                               f'known: {sorted(FORCE_TO_N)}')
    if torque_units not in TORQUE_TO_NM:
        raise CalibrationError(f'{path}: unsupported TorqueUnits {torque_units!r}; '
                               f'known: {sorted(TORQUE_TO_NM)}')
    rows: dict[str, list[float]] = {}
    maxima: dict[str, float] = {}
    for axis in cal.findall('UserAxis'):
        name = axis.get('Name', '')
        if name not in AXES:
            raise CalibrationError(f'{path}: UserAxis with unknown Name {name!r}')
        if name in rows:
            raise CalibrationError(f'{path}: UserAxis {name} appears twice')
        values = _floats(axis.get('values', ''), f'UserAxis {name} values', path)
        if len(values) != 6:
            raise CalibrationError(f'{path}: UserAxis {name} has {len(values)} values, expected 6 '
                                   '(one per gauge)')
        rows[name] = values
        maxima[name] = _floats(axis.get('max', 'nan'), f'UserAxis {name} max', path)[0] \
            if axis.get('max') is not None else math.nan
    missing = [a for a in AXES if a not in rows]
    if missing:
        raise CalibrationError(f'{path}: missing UserAxis rows {missing}')
    scale = np.array([FORCE_TO_N[force_units]] * 3 + [TORQUE_TO_NM[torque_units]] * 3)
    matrix = np.array([rows[a] for a in AXES]) * scale[:, None]
    rated = np.array([maxima[a] for a in AXES]) * scale
    if not np.all(np.isfinite(rated) & (rated > 0)):
        raise CalibrationError(f'{path}: every UserAxis needs a positive max (rated range)')
    if abs(np.linalg.det(matrix)) < 1e-300 or np.linalg.matrix_rank(matrix) < 6:
        raise CalibrationError(f'{path}: the UserAxis matrix is singular')
    return Calibration(
        serial=root.get('Serial', ''), body_style=root.get('BodyStyle', ''), matrix=matrix,
        rated_max=rated, force_units=force_units, torque_units=torque_units,
        output_range_v=float(cal.get('OutputRange', '10') or 10))


# Rated ranges of an ATI Gamma SI-65-5 (the paper's sensor), used when no .cal file is given.
GAMMA_SI_65_5_MAX = np.array([65.0, 65.0, 200.0, 5.0, 5.0, 5.0])
