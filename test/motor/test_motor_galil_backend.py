"""GalilMotor and GalilClient against the DMC emulator on 127.0.0.1 (no ROS)."""
import math
import time

import pytest

from galil_emulator import GalilEmulator

from flap_motor.backends.galil import GalilMotor
from flap_motor.backends.galil_client import GalilClient, GalilError
from flap_motor.backends.sim_pitch import SimPitchArm
from flap_motor.controller import MotorController
from flap_common.kinematics import midstroke_phases
from flap_motor.limits import MotorLimits
from flap_motor.state_machine import Mode
from flap_motor.watchdog import Watchdog

CPW = 3200 * 2.5      # counts per rev x gear ratio


@pytest.fixture
def emu():
    e = GalilEmulator()
    yield e
    e.close()


def make_motor(emu):
    client = GalilClient('127.0.0.1', emu.port, timeout_s=2.0)
    return GalilMotor(client, axis='A', counts_per_wingbeat=CPW, top_counts=0.0,
                      kinematics='fourbar', pitch=SimPitchArm(0, 0.1, 0.0), t_ns=time.monotonic_ns())


def test_client_replies_and_error_text(emu):
    c = GalilClient('127.0.0.1', emu.port)
    assert c.command('SHA') == ''
    assert c.query_float('TPA') == 0.0
    with pytest.raises(GalilError, match='1 Unrecognized command'):
        c.command('XYZ')
    assert emu.sent('TC1'), 'the error text is fetched with TC1'
    with pytest.raises(ValueError, match='one Galil command'):
        c.command('SHA;BGA')
    c.close()


def test_jog_commands_from_frequency(emu):
    m = make_motor(emu)
    assert emu.sent('SHA'), 'motor enabled at start'
    m.set_frequency(time.monotonic_ns(), 2.0, 4.0)
    assert emu.sent('ACA=') == [f'ACA={int(4.0 * CPW)}']
    assert emu.sent('DCA=') == [f'DCA={int(4.0 * CPW)}']
    assert emu.sent('JGA=') == [f'JGA={int(2.0 * CPW)}']
    assert emu.sent('BGA') == ['BGA']
    m.set_frequency(time.monotonic_ns(), 3.0, 4.0)      # already moving: new speed, no BG
    assert emu.sent('JGA=')[-1] == f'JGA={int(3.0 * CPW)}' and emu.sent('BGA') == ['BGA']
    m.stop(time.monotonic_ns(), 4.0)
    assert emu.sent('STA') == ['STA']
    m.close()


def test_phase_frequency_and_wingbeats_from_position(emu):
    m = make_motor(emu)
    m.set_frequency(time.monotonic_ns(), 4.0, 20.0)
    beats, reading = [], None
    t_end = time.monotonic() + 2.5
    while time.monotonic() < t_end:
        reading = m.poll(time.monotonic_ns())
        beats += reading.crossings
        time.sleep(0.005)
    assert reading.frequency_hz == pytest.approx(4.0, rel=1e-3) and reading.frequency_settled
    before = emu.axis('A').pos
    reading = m.poll(time.monotonic_ns())
    after = emu.axis('A').pos
    lo, hi = (2 * math.pi * (p / CPW) for p in (before, after))
    unwrapped = lo + (reading.phase_rad - lo) % (2 * math.pi)
    assert lo - 1e-3 <= unwrapped <= hi + 1e-3, 'phase from TP, between the positions around the poll'
    steady = beats[2:]
    assert len(steady) >= 5
    span = (steady[-1].t_ns - steady[0].t_ns) / 1e9 / (len(steady) - 1)
    assert span == pytest.approx(0.25, rel=0.03)    # poll-latency limited under CPU load
    assert [b.index for b in beats] == list(range(1, len(beats) + 1))
    m.close()


def test_error_reply_becomes_fault_with_tc1_text(emu):
    m = make_motor(emu)
    ctl = MotorController(m, MotorLimits(), Watchdog(0.0))
    emu.inject_error('JGA=', 22, 'Begin not valid while running')
    ok, msg = ctl.set_wingbeat(time.monotonic_ns(), 2.0)
    assert not ok and '22 Begin not valid while running' in msg
    tick = ctl.tick(time.monotonic_ns())
    assert tick.mode == Mode.FAULT and '22 Begin not valid while running' in tick.reason
    assert emu.sent('STA'), 'a fault stops the axis'
    ok, msg = ctl.set_wingbeat(time.monotonic_ns(), 1.0)
    assert not ok and 'FAULT' in msg
    m.close()


def test_estop_switches_the_motor_off_once_stopped(emu):
    m = make_motor(emu)
    m.set_frequency(time.monotonic_ns(), 2.0, 40.0)
    time.sleep(0.2)
    m.estop(time.monotonic_ns(), 40.0)
    assert emu.sent('DCA=')[-1] == f'DCA={int(40.0 * CPW)}' and emu.sent('STA')
    deadline = time.monotonic() + 3
    while time.monotonic() < deadline and not emu.sent('MOA'):
        m.poll(time.monotonic_ns())
        time.sleep(0.01)
    assert emu.sent('MOA') and emu.axis('A').vel == 0
    # a stop after the e-stop parks at midstroke: the motor is enabled again first
    m.stop(time.monotonic_ns(), 4.0)
    deadline = time.monotonic() + 10
    reading = m.poll(time.monotonic_ns())
    while time.monotonic() < deadline and not reading.frequency_settled:
        reading = m.poll(time.monotonic_ns())
        time.sleep(0.01)
    assert reading.frequency_settled and emu.sent('PRA=')
    sent = emu.sent()
    assert sent.index('SHA', sent.index('MOA')) < sent.index('BGA', sent.index('MOA'))
    frac = (emu.axis('A').pos / CPW) % 1.0
    assert min(abs(frac - p / (2 * math.pi)) for p in midstroke_phases('fourbar')) < 1e-3
    m.close()


def test_unreachable_controller_is_a_clear_error():
    emu = GalilEmulator()
    port = emu.port
    emu.close()
    with pytest.raises(OSError):
        GalilClient('127.0.0.1', port, timeout_s=0.5)


def test_pitch_on_a_second_galil_axis(emu):
    from flap_motor.backends.galil import GalilPitchAxis
    client = GalilClient('127.0.0.1', emu.port)
    cpr, rate = 20000.0, math.radians(20.0)
    arm = GalilPitchAxis(client, 'B', counts_per_rad=cpr, zero_counts=500.0, rate_radps=rate,
                         settle_s=0.1, t_ns=time.monotonic_ns())
    assert 'SHB' in emu.sent() and arm.settled(time.monotonic_ns())
    target = math.radians(8.0)
    arm.command(time.monotonic_ns(), target)
    assert emu.sent('PAB=') == [f'PAB={int(round(500 + target * cpr))}']
    assert emu.sent('SPB=') == [f'SPB={int(round(rate * cpr))}'] and 'BGB' in emu.sent()
    time.sleep(0.1)
    arm.command(time.monotonic_ns(), -target)       # new target while moving: stop first
    assert emu.sent('STB') and len(emu.sent('PAB=')) == 1
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not arm.settled(time.monotonic_ns()):
        arm.update(time.monotonic_ns())
        time.sleep(0.01)
    assert emu.sent('PAB=')[-1] == f'PAB={int(round(500 - target * cpr))}'
    assert arm.settled(time.monotonic_ns())
    assert arm.position(time.monotonic_ns()) == pytest.approx(-target, abs=1 / cpr)
    client.close()


def test_lost_connection_latches_fault(emu):
    m = make_motor(emu)
    ctl = MotorController(m, MotorLimits(), Watchdog(0.0))
    assert ctl.set_wingbeat(time.monotonic_ns(), 1.0)[0]
    assert ctl.tick(time.monotonic_ns()).mode == Mode.RAMPING
    emu.drop_clients()
    tick = ctl.tick(time.monotonic_ns())
    assert tick.mode == Mode.FAULT and 'closed the connection' in tick.reason
    assert any('CUT MOTOR POWER' in text for _, text in tick.logs), 'says what the operator must do'
    assert not ctl.set_wingbeat(time.monotonic_ns(), 1.0)[0]
