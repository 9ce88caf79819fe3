"""The fan's rpm-for-speed table: ``points: [[wind_speed_mps, fan_rpm], ...]`` in a YAML file.

The fan is commanded in rpm, the user asks for m/s. Both columns must increase strictly
(one rpm per speed, one speed per rpm); between points the table is interpolated linearly and a
speed outside it is refused with a message naming the table: the table is measured on the rig
(pitot or the tunnel's own display), never extrapolated.
"""
from __future__ import annotations

import bisect
import math
from pathlib import Path
from typing import Sequence, Union


class CalibrationError(ValueError):
    """A table that cannot be used, or a speed it does not cover; the message says which."""


class FanCalibration:
    """Monotonic piecewise-linear map between freestream speed [m/s] and fan speed [rpm]."""

    def __init__(self, points: Sequence[Sequence[float]], source: str = '<table>') -> None:
        self.source = source
        try:
            pts = [(float(p[0]), float(p[1])) for p in points]
        except (TypeError, ValueError, IndexError) as exc:
            raise CalibrationError(f'fan calibration {source}: points must be pairs '
                                   f'[wind_speed_mps, fan_rpm] ({exc})') from exc
        if any(len(p) != 2 for p in points):
            raise CalibrationError(f'fan calibration {source}: points must be pairs [wind_speed_mps, fan_rpm]')
        if len(pts) < 2:
            raise CalibrationError(f'fan calibration {source}: needs at least 2 points, got {len(pts)}')
        for u, rpm in pts:
            if not (math.isfinite(u) and math.isfinite(rpm) and u >= 0 and rpm >= 0):
                raise CalibrationError(f'fan calibration {source}: point [{u}, {rpm}] must be finite '
                                       'and >= 0 (m/s, rpm)')
        for (u0, r0), (u1, r1) in zip(pts, pts[1:]):
            if not (u1 > u0 and r1 > r0):
                raise CalibrationError(
                    f'fan calibration {source}: not strictly increasing at [{u0}, {r0}] -> '
                    f'[{u1}, {r1}]; sort the points by speed, one rpm per speed')
        self.speeds = [p[0] for p in pts]
        self.rpms = [p[1] for p in pts]

    @classmethod
    def load(cls, path: Union[str, Path]) -> 'FanCalibration':
        """Read ``points:`` from a YAML file (errors name the file)."""
        import yaml
        p = Path(path).expanduser()
        try:
            data = yaml.safe_load(p.read_text(encoding='utf-8'))
        except OSError as exc:
            raise CalibrationError(f'fan calibration file {p}: cannot read it ({exc.strerror})') from exc
        except yaml.YAMLError as exc:
            raise CalibrationError(f'fan calibration file {p}: not valid YAML ({exc})') from exc
        if not isinstance(data, dict) or 'points' not in data:
            raise CalibrationError(f'fan calibration file {p}: expected a mapping with '
                                   '`points: [[wind_speed_mps, fan_rpm], ...]`')
        return cls(data['points'], str(p))

    @property
    def range_text(self) -> str:
        return f'{self.speeds[0]:g}..{self.speeds[-1]:g} m/s'

    def rpm_for(self, wind_speed_mps: float) -> float:
        """Fan rpm for a freestream speed; 0 m/s is always 0 rpm (fan off)."""
        u = float(wind_speed_mps)
        if u == 0.0:
            return 0.0
        if not (self.speeds[0] <= u <= self.speeds[-1]):
            raise CalibrationError(
                f'wind speed {u:g} m/s refused: outside the fan calibration table {self.source} '
                f'({self.range_text}); measure more points and add them to the table')
        return _interp(u, self.speeds, self.rpms)

    def speed_for(self, rpm: float) -> float:
        """Inverse: the table's speed for a fan rpm (NaN outside the table)."""
        r = float(rpm)
        if not (self.rpms[0] <= r <= self.rpms[-1]):
            return math.nan
        return _interp(r, self.rpms, self.speeds)


def _interp(x: float, xs: list[float], ys: list[float]) -> float:
    i = min(max(bisect.bisect_right(xs, x) - 1, 0), len(xs) - 2)
    x0, x1, y0, y1 = xs[i], xs[i + 1], ys[i], ys[i + 1]
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
