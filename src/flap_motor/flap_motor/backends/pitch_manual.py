"""Pitch arm moved by the operator (``manual`` pitch backend).

``set_pitch`` asks the operator to move the arm; the angle counts once they confirm it
(``/motor/confirm_pitch``). The operator's confirmation is the measurement: until the first
one the angle is unknown (NaN); with no move asked for, the arm counts as settled (there is
no setpoint to be away from), and after a ``set_pitch`` it is settled only once confirmed.
"""
from __future__ import annotations

import math

from flap_motor.ramp import NS


class ManualPitchArm:
    simulated = False
    hold = ''

    def __init__(self, settle_s: float = 0.0) -> None:
        self.setpoint = math.nan
        self._confirmed = math.nan
        self.pending = False
        self.settle_ns = int(round(settle_s * NS))
        self._confirmed_ns = 0
        self.prompts: list[str] = []     # the node logs these

    def command(self, t_ns: int, pitch_rad: float) -> None:
        self.setpoint = pitch_rad
        self.pending = not (pitch_rad == self._confirmed)
        if self.pending:
            self.prompts.append(
                f'MOVE THE PITCH ARM by hand to {math.degrees(pitch_rad):.2f} deg '
                f'({pitch_rad:.4f} rad), then call /motor/confirm_pitch (std_srvs/Trigger)')

    def confirm(self, t_ns: int) -> str:
        """The operator says the arm is at the setpoint; raise if nothing waits."""
        if not self.pending:
            raise RuntimeError('no pitch move is waiting for confirmation (call /motor/set_pitch '
                               'first)')
        self._confirmed, self.pending, self._confirmed_ns = self.setpoint, False, int(t_ns)
        return (f'pitch confirmed at {math.degrees(self._confirmed):.2f} deg by the operator')

    def update(self, t_ns: int) -> str:
        return ''

    def close(self) -> None:
        pass

    def position(self, t_ns: int) -> float:
        return self._confirmed

    def settled(self, t_ns: int) -> bool:
        return not self.pending and t_ns >= self._confirmed_ns + self.settle_ns
