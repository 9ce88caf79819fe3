"""AkdPitchArm against the AKD emulator (pymodbus server) on 127.0.0.1 (no ROS): the lab's
register map and move sequence, the angle from the position register, and the faults."""
import math
import time

import pytest

from akd_emulator import AkdEmulator

from flap_motor.backends.pitch_akd import AkdConfig, AkdError, AkdPitchArm

OFFSET = 52238083
CPD = 16 * 29850.74


@pytest.fixture
def emu():
    e = AkdEmulator(position_counts=-OFFSET + int(round(2.0 * CPD)))   # the arm at 2 deg
    yield e
    e.close()


def make_arm(emu, **kw):
    return AkdPitchArm(AkdConfig(host='127.0.0.1', port=emu.port, **kw), settle_s=0.2,
                       t_ns=time.monotonic_ns())


def update_until(arm, pred, timeout, what):
    deadline = time.monotonic() + timeout
    faults = []
    while time.monotonic() < deadline:
        t = time.monotonic_ns()
        f = arm.update(t)
        if f:
            faults.append(f)
        if pred(t, faults):
            return faults
        time.sleep(0.02)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}; faults {faults}')


def test_enable_move_sequence_and_measured_angle(emu):
    arm = make_arm(emu)
    assert emu.written('DRV.EN') == [1]
    assert math.degrees(arm.position(0)) == pytest.approx(2.0, abs=1e-5)
    update_until(arm, lambda t, f: arm.settled(t), 30, 'settled (and disabled) at start')
    n0 = len(emu.writes)
    arm.command(time.monotonic_ns(), math.radians(-5.0))
    assert not arm.settled(time.monotonic_ns()), 'a new target is not settled'
    update_until(arm, lambda t, f: arm.settled(t), 30, 'the move completes')
    names = [n for n, _ in emu.writes[n0:]]
    assert names == ['DRV.EN', 'MT.NUM', 'MT.LOAD', 'MT.ACC', 'MT.DEC', 'MT.V', 'MT.P', 'MT.CTRL',
                     'MT.SET', 'MT.MOVE', 'DRV.DIS'], 'the lab order: enabled to move, ' \
        'disabled once arrived and settled, before it is reported settled'
    assert emu.written('MT.P') == [round(-7.0 * CPD)], 'relative to the measured position'
    assert emu.written('MT.V') == [round(100 * 17476.3)]
    assert emu.written('MT.ACC') == emu.written('MT.DEC') == [round(1000 * 17476.3)]
    assert emu.written('MT.CTRL') == [1]
    assert not emu.enabled, 'the drive is disabled while the arm is reported settled'
    assert arm.update(time.monotonic_ns()) == ''
    assert math.degrees(arm.position(0)) == pytest.approx(-5.0, abs=0.05)
    assert emu.refusals == []
    arm.close()


def test_limit_switch_is_a_fault_and_holds(emu):
    arm = make_arm(emu)
    arm.command(time.monotonic_ns(), math.radians(10.0))
    emu.set_limit(2)
    faults = update_until(arm, lambda t, f: f, 30, 'the limit fault')
    assert 'limit switch active' in faults[0] and '618' in faults[0]
    assert arm.hold and not arm.settled(time.monotonic_ns())
    emu.set_limit(0)
    update_until(arm, lambda t, f: not arm.hold, 30, 'the limit released')
    arm.close()


def test_drive_fault_stops_the_move_and_refuses_writes(emu):
    arm = make_arm(emu)
    arm.command(time.monotonic_ns(), math.radians(12.0))
    update_until(arm, lambda t, f: emu.moving, 30, 'the move running (sent by the I/O thread)')
    emu.inject_fault()
    faults = update_until(arm, lambda t, f: f, 30, 'the move ended outside tolerance')
    assert 'outside akd.tolerance_deg' in faults[0]
    arm.command(time.monotonic_ns(), 0.0)
    faults = update_until(arm, lambda t, f: any('refused writing' in x for x in f), 30,
                          'the refused write')
    arm.close()


def test_enabled_while_measuring_when_asked_and_a_self_disable_is_a_fault(emu):
    arm = make_arm(emu, disable_while_measuring=False)
    arm.command(time.monotonic_ns(), math.radians(3.0))
    update_until(arm, lambda t, f: arm.settled(t), 30, 'arrived')
    assert emu.written('DRV.DIS') == [] and emu.enabled
    emu.inject_fault()
    faults = update_until(arm, lambda t, f: f, 30, 'the fault while holding')
    assert 'disabled itself' in faults[0]
    assert not arm.settled(time.monotonic_ns())
    arm.close()


def test_a_drift_while_disabled_for_measuring_is_a_fault(emu):
    arm = make_arm(emu)
    arm.command(time.monotonic_ns(), math.radians(3.0))
    update_until(arm, lambda t, f: arm.settled(t), 30, 'arrived, settled, disabled')
    assert emu.written('DRV.DIS') and not emu.enabled
    emu.inject_fault(droop_counts_per_s=0.5 * CPD)        # the arm sinks 0.5 deg/s
    faults = update_until(arm, lambda t, f: f, 30, 'the drift fault')
    assert 'drifted' in faults[0] and 'akd.tolerance_deg' in faults[0]
    assert not arm.settled(time.monotonic_ns())
    arm.close()


def test_a_hung_drive_never_blocks_the_caller(emu):
    arm = make_arm(emu, io_timeout_s=1.0)
    update_until(arm, lambda t, f: arm.settled(t), 30, 'settled')
    emu.hang(True)
    try:
        worst = 0.0
        deadline = time.monotonic() + 3.0
        faults = []
        while time.monotonic() < deadline:
            t0 = time.monotonic()
            arm.command(time.monotonic_ns(), math.radians(1.0))
            f = arm.update(time.monotonic_ns())
            arm.position(0)
            arm.settled(time.monotonic_ns())
            worst = max(worst, time.monotonic() - t0)
            if f:
                faults.append(f)
            time.sleep(0.008)
        assert worst < 0.1, f'a call into the arm (io_timeout_s 1 s) took {worst:.4f} s while the drive hangs'
        assert any('failed' in f for f in faults), faults
    finally:
        emu.hang(False)
        arm.close()


def test_move_that_never_completes_times_out(emu):
    arm = make_arm(emu, timeout_s=1.5)
    emu.stall_next_move()
    arm.command(time.monotonic_ns(), math.radians(4.0))
    faults = update_until(arm, lambda t, f: f, 30, 'the timeout fault')
    assert 'did not complete within akd.timeout_s = 1.5 s' in faults[0]
    assert emu.moving, 'the drive still reports moving'
    arm.close()


def test_unreachable_drive_is_a_clear_error():
    e = AkdEmulator()
    port = e.port
    e.close()
    with pytest.raises(AkdError, match='akd.host'):
        AkdPitchArm(AkdConfig(host='127.0.0.1', port=port, io_timeout_s=0.5), 0.0, 0)
