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
    """The body pitch actuator: sim, akd, galil or manual. ``position`` is always measured.

    Every arm has every member below; callers never probe for one."""

    setpoint: float
    simulated: bool
    hold: str                 # a condition that blocks /motor/reset ('' if none)
    prompts: list[str]        # instructions for the operator; the node logs and empties it

    def command(self, t_ns: int, pitch_rad: float) -> None:
        """Move to ``pitch_rad``; returns at once."""

    def update(self, t_ns: int) -> str:
        """Read the device; return a fault text ('' if none)."""

    def position(self, t_ns: int) -> float: ...

    def settled(self, t_ns: int) -> bool: ...

    def confirm(self, t_ns: int) -> str:
        """The operator confirms the arm is at the setpoint (manual arm); every other arm
        raises RuntimeError naming why it needs no confirmation."""

    def close(self) -> None: ...


def no_confirmation(kind: str) -> str:
    """The RuntimeError text of ``confirm`` for an arm that measures its own angle."""
    return (f'the {kind} pitch arm measures its angle itself: only the manual pitch arm is '
            'confirmed by the operator')


class MotorBackend(Protocol):
    """Commands return at once (the move follows a ramp); they raise on device errors."""

    kinematics: str
    pitch: PitchArm
    lease_s: float            # > 0: the controller itself stops the axis this long (plus its
                              # stopping time) after the host stops renewing; 0: no hardware

    def quantised_rate(self, rate_hzps: float) -> float:
        """The ramp rate the device will really use; ValueError if it cannot."""

    def set_frequency(self, t_ns: int, frequency_hz: float, rate_hzps: float) -> None: ...

    def stop(self, t_ns: int, rate_hzps: float) -> None:
        """Ramp to zero and park the wings at midstroke."""

    def estop(self, t_ns: int, rate_hzps: float) -> None:
        """Fastest safe stop; no parking."""

    def set_pitch(self, t_ns: int, pitch_rad: float) -> None: ...

    def poll(self, t_ns: int) -> MotorReading: ...

    def close(self) -> None: ...
