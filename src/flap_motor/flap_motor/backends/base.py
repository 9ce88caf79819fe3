"""What the motor node needs from a backend (sim or a real controller)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from flap_motor.ramp import Crossing


@dataclass(frozen=True)
class MotorReading:
    """The wingbeat motor and pitch arm at one instant (SI units, radians)."""

    t_ns: int
    phase_rad: float
    frequency_hz: float
    frequency_rate_hzps: float
    frequency_setpoint_hz: float
    frequency_settled: bool
    pitch_rad: float
    pitch_setpoint_rad: float
    pitch_settled: bool
    crossings: list[Crossing] = field(default_factory=list)
    fault: str = ''           # non-empty: the device reports an error (latches FAULT)
    hold: str = ''            # non-empty: a condition that still holds; /motor/reset waits for it
    estop_input: bool = False  # the hardware e-stop input is active (latches ESTOP)

    @property
    def moving(self) -> bool:
        return self.frequency_hz > 0.0 or not self.frequency_settled


class PitchArm(Protocol):
    """The body pitch actuator: sim, akd, galil or manual. ``position`` is always measured."""

    setpoint: float
    simulated: bool

    def command(self, t_ns: int, pitch_rad: float) -> None: ...

    def update(self, t_ns: int) -> str:
        """Read the device; return a fault text ('' if none)."""

    def position(self, t_ns: int) -> float: ...

    def settled(self, t_ns: int) -> bool: ...


class MotorBackend(Protocol):
    """Commands return at once (the move follows a ramp); they raise on device errors."""

    kinematics: str

    def set_frequency(self, t_ns: int, frequency_hz: float, rate_hzps: float) -> None: ...

    def stop(self, t_ns: int, rate_hzps: float) -> None:
        """Ramp to zero and park the wings at midstroke."""

    def estop(self, t_ns: int, rate_hzps: float) -> None:
        """Fastest safe stop; no parking."""

    def set_pitch(self, t_ns: int, pitch_rad: float) -> None: ...

    def poll(self, t_ns: int) -> MotorReading: ...

    def close(self) -> None: ...
