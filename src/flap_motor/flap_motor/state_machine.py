"""Motor modes: IDLE, RAMPING, RUNNING, FAULT, ESTOP (values of flap_msgs/WingState.mode).

FAULT (device error) and ESTOP (e-stop pressed) latch: no command is accepted until
``reset``, which is allowed only once the wings stand still. Otherwise the mode follows the
motion: IDLE at rest with a zero setpoint, RUNNING settled on a non-zero setpoint, RAMPING
in between.
"""
from __future__ import annotations

from flap_common.codes import WingMode as Mode


class CommandRefused(RuntimeError):
    """A command the current mode does not allow; the message says why and what to do."""


class MotorStateMachine:
    """Mode and latched reason of the wingbeat motor."""

    def __init__(self) -> None:
        self.mode = Mode.IDLE
        self.reason = ''

    @property
    def latched(self) -> bool:
        return self.mode in (Mode.FAULT, Mode.ESTOP)

    def require_commandable(self) -> None:
        """Raise CommandRefused in FAULT or ESTOP."""
        if self.latched:
            raise CommandRefused(f'motor is in {self.mode.name} ({self.reason}); '
                                 'wait for the wings to stop and call /motor/reset')

    def fault(self, reason: str) -> None:
        """Latch FAULT (an ESTOP stays ESTOP)."""
        if self.mode != Mode.ESTOP:
            self.mode, self.reason = Mode.FAULT, reason

    def estop(self, reason: str) -> None:
        self.mode, self.reason = Mode.ESTOP, reason

    def reset(self, moving: bool) -> None:
        """Clear FAULT/ESTOP; refused while the wings still move."""
        if moving:
            raise CommandRefused('reset refused: the wings are still moving; wait until they stop')
        self.mode, self.reason = Mode.IDLE, ''

    def update(self, frequency_hz: float, setpoint_hz: float, at_setpoint: bool) -> Mode:
        """Follow the motion (no effect while latched); return the mode."""
        if not self.latched:
            if setpoint_hz == 0.0 and frequency_hz == 0.0 and at_setpoint:
                self.mode = Mode.IDLE
            elif at_setpoint:
                self.mode = Mode.RUNNING
            else:
                self.mode = Mode.RAMPING
        return self.mode
