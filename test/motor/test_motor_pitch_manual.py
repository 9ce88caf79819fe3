"""The manual pitch arm: the angle is the operator's confirmation, never the setpoint."""
import math

import pytest

from flap_motor.backends.pitch_manual import ManualPitchArm


def test_angle_counts_only_once_confirmed():
    arm = ManualPitchArm(settle_s=0.0)
    assert math.isnan(arm.position(0)) and arm.settled(0), 'unknown angle, no move asked for'
    with pytest.raises(RuntimeError, match='no pitch move is waiting'):
        arm.confirm(0)
    arm.command(1, math.radians(4.0))
    assert 'MOVE THE PITCH ARM by hand to 4.00 deg' in arm.prompts[-1]
    assert math.isnan(arm.position(2)) and not arm.settled(2), 'the setpoint is not a measurement'
    assert '4.00 deg' in arm.confirm(3)
    assert arm.position(4) == pytest.approx(math.radians(4.0)) and arm.settled(4)
    arm.command(5, math.radians(-2.0))
    assert arm.position(6) == pytest.approx(math.radians(4.0)) and not arm.settled(6)
