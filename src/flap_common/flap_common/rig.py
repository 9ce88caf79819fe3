"""Rig geometry: the paper's Table 1 as defaults, loadable from YAML or a RigDescription."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping

from flap_common.frames import rotation_rpy

__all__ = ['Rig', 'rotation_rpy']


@dataclass(frozen=True)
class Rig:
    """Geometry used to reduce F/T data to coefficients (SI units, radians).

    Defaults are the robot of Gissler & Breuer, Table 1.
    """

    chord_m: float = 0.10
    span_m: float = 0.25            # single wing span l
    tip_radius_m: float = 0.313     # R, wing tip to flapping axis
    amplitude_rad: float = math.pi / 6
    wing_area_m2: float = 2 * 0.10 * 0.25
    le_offset_m: float = 0.063      # sensor centre to leading edge along +x
    sensor_serial: str = field(default='FT43243')
    # ft_sensor axes in the body frame: roll, pitch, yaw about fixed x, y, z (REP 103); F_b = R F_s
    sensor_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ('chord_m', 'span_m', 'tip_radius_m', 'wing_area_m2'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'rig: {name} must be a positive finite number, got {value!r}')
        if not (0 < self.amplitude_rad < math.pi / 2):
            raise ValueError(f'rig: amplitude_rad must be in (0, pi/2), got {self.amplitude_rad!r}')
        if self.span_m > self.tip_radius_m:
            raise ValueError(f'rig: span_m ({self.span_m}) cannot exceed tip_radius_m ({self.tip_radius_m})')
        if not math.isfinite(self.le_offset_m):
            raise ValueError('rig: le_offset_m must be finite')
        try:
            rpy = tuple(float(v) for v in self.sensor_rpy_rad)
        except (TypeError, ValueError):
            rpy = ()
        if len(rpy) != 3 or not all(math.isfinite(v) for v in rpy):
            raise ValueError('rig: sensor_rpy_rad must be three finite angles [roll, pitch, yaw] in radians, '
                             f'got {self.sensor_rpy_rad!r}')
        object.__setattr__(self, 'sensor_rpy_rad', rpy)

    @property
    def sensor_rotation(self):
        """R = Rz(yaw) Ry(pitch) Rx(roll): ft_sensor axes to body axes (F_b = R F_s)."""
        return rotation_rpy(*self.sensor_rpy_rad)

    @property
    def sensor_aligned(self) -> bool:
        return self.sensor_rpy_rad == (0.0, 0.0, 0.0)

    @property
    def span_ratio(self) -> float:
        """l_hat = l / R."""
        return self.span_m / self.tip_radius_m

    def strouhal(self, frequency_hz: float, wind_speed_mps: float) -> float:
        """St = 2 R sin(theta_m) f / U (Table 1's definition)."""
        if wind_speed_mps <= 0:
            return math.nan
        return 2 * self.tip_radius_m * math.sin(self.amplitude_rad) * frequency_hz / wind_speed_mps

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> 'Rig':
        """Build from a mapping (YAML, a message's fields); unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f'rig: unknown keys {sorted(unknown)}; known keys are {sorted(known)}')
        return cls(**dict(data))

    @classmethod
    def from_msg(cls, msg: Any) -> 'Rig':
        """Build from a flap_msgs/RigDescription (or anything with the same attributes).

        A description recorded before ``sensor_rpy_rad`` existed means an aligned sensor."""
        values = {f.name: getattr(msg, f.name) for f in fields(cls) if hasattr(msg, f.name)}
        if 'sensor_rpy_rad' in values:
            values['sensor_rpy_rad'] = tuple(float(v) for v in values['sensor_rpy_rad'])
        return cls(**values)

    @classmethod
    def from_yaml(cls, path: str) -> 'Rig':
        import yaml
        with open(path, encoding='utf-8') as fh:
            data = yaml.safe_load(fh) or {}
        if not isinstance(data, Mapping):
            raise ValueError(f'{path}: a rig file must be a mapping of rig fields')
        data = data.get('rig', data)
        return cls.from_mapping(data)

