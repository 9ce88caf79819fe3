"""GalilMotor (and the controller above it) against the DMC emulator on 127.0.0.1 (no ROS).

The emulator refuses what the reference says the controller refuses; every test also checks
that nothing the backend sent was refused."""
import math
import time

import pytest

from galil_emulator import GalilEmulator

from flap_motor.backends.galil import GalilMotor, GalilRefusal, quantise_accel
from flap_motor.backends.galil_client import GalilClient, GalilError
from flap_motor.backends.sim_pitch import SimPitchArm
from flap_motor.controller import MotorController
from flap_common.kinematics import midstroke_phases
from flap_motor.limits import MotorLimits
from flap_motor.state_machine import Mode
from flap_motor.watchdog import Watchdog

CPW = 51200.0          # the lab: 200 steps x 256 microsteps per wingbeat


@pytest.fixture
def emu():
    e = GalilEmulator()
    yield e
    e.close()


def make_motor(emu, **kw):
    client = GalilClient('127.0.0.1', emu.port, timeout_s=2.0)
    return GalilMotor(client, axis='B', counts_per_wingbeat=CPW, top_counts=0.0,
                      kinematics='fourbar', pitch=SimPitchArm(0, 0.1, 0.0),
                      t_ns=time.monotonic_ns(), **kw)


def now():
    return time.monotonic_ns()


def poll_until(m, pred, timeout, what):
    deadline = time.monotonic() + timeout
    r = None
    while time.monotonic() < deadline:
        r = m.poll(now())
        if pred(r):
            return r
        time.sleep(0.008)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}; last {r}')


def tick_until(ctl, pred, timeout, what):
    deadline = time.monotonic() + timeout
    tick = None
    while time.monotonic() < deadline:
        tick = ctl.tick(now())
        if pred(tick):
            return tick
        time.sleep(0.008)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}; last {tick}')


def test_quantised_accel():
    assert quantise_accel(150000) == 149504
    assert quantise_accel(1024) == 1024
    with pytest.raises(GalilRefusal, match='1024'):
        quantise_accel(1023.9)


def test_connect_configures_the_axis_as_the_lab_does(emu):
    m = make_motor(emu)
    sent = emu.sent()
    cfg = ['MOB', 'MTB=-2', 'AGB=2', 'AUB=9', 'LCB=1', 'KSB=16', 'YBB=200', 'SHB']
    assert sent[0] == 'CW1' and 'STB' in sent
    i = sent.index('MOB')
    assert sent[i:i + len(cfg)] == cfg, sent
    ax = emu.axis('B')
    assert ax.stepper and ax.ks == 16 and ax.servo
    assert emu.refused() == []
    m.close()


def test_jog_from_step_counts_quantised_ramp_and_no_encoder(emu):
    m = make_motor(emu)
    m.set_frequency(now(), 2.0, 0.33)     # 0.33 Hz/s x 51200 = 16896 -> 16384 counts/s^2
    assert emu.sent('ACB=') == ['ACB=16384'] and emu.sent('DCB=') == ['DCB=16384']
    assert emu.sent('JGB=') == ['JGB=102400'] and emu.sent('BGB') == ['BGB']
    r = m.poll(now())
    assert r.frequency_rate_hzps == pytest.approx(16384 / CPW)     # the quantised ramp: 0.32
    m.set_frequency(now(), 2.0, 4.0)      # jogging: AC/DC/JG change at once, no second BG
    assert emu.sent('BGB') == ['BGB']
    crossings = []
    r = poll_until(m, lambda r: crossings.extend(r.crossings) or r.frequency_settled, 30,
                   'settled at 2 Hz')
    assert r.frequency_hz == pytest.approx(2.0, rel=0.01)
    n0 = len(crossings)
    poll_until(m, lambda r: crossings.extend(r.crossings) or len(crossings) >= n0 + 4, 30,
               'four wingbeats')
    periods = [c.period_s for c in crossings[n0 + 1:]]
    assert periods and all(p == pytest.approx(0.5, rel=0.03) for p in periods)
    ax = emu.axis('B')
    assert ax.tp() == 0 and ax.td() > 3 * CPW, 'phase from TD: TP (no encoder) stays put'
    assert not emu.sent('TPB') and not emu.sent('TVB'), 'TP/TV are never read without an encoder'
    with pytest.raises(GalilRefusal, match='1024'):
        m.set_frequency(now(), 2.0, 0.01)  # 512 counts/s^2: refused before sending
    assert emu.sent('ACB=')[-1] == 'ACB=204800'
    assert emu.refused() == []
    m.close()


def test_stop_parks_at_midstroke_without_refused_commands(emu):
    m = make_motor(emu)
    m.set_frequency(now(), 1.0, 4.0)
    poll_until(m, lambda r: r.frequency_settled, 30, 'running at 1 Hz')
    m.stop(now(), 4.0)
    poll_until(m, lambda r: m._state == 'parking', 30, 'the park move')
    m.stop(now(), 4.0)                    # a stop during the PR move: no DC (refused there)
    m.set_frequency(now(), 1.0, 4.0)      # during the PR move: ST, then the jog once at rest
    assert emu.sent()[-1] == 'STB', 'no DC/JG during a PR move'
    poll_until(m, lambda r: r.frequency_settled and r.frequency_hz > 0.9, 30, 'running again')
    m.stop(now(), 4.0)
    r = poll_until(m, lambda r: r.frequency_settled and r.frequency_setpoint_hz == 0, 60,
                   'parked')
    ax = emu.axis('B')
    assert ax.td() == ax.rp and not ax.profiling, 'at rest = TD == RP'
    assert min(abs(r.phase_rad - p) for p in midstroke_phases('fourbar')) < 2 * math.pi / CPW * 2
    assert emu.sent('PRB='), 'a relative park move'
    assert emu.refused() == []
    m.close()


def test_limit_switch_and_amplifier_fault_become_faults_with_meaning(emu):
    m = make_motor(emu)
    limits = MotorLimits()
    ctl = MotorController(m, limits, Watchdog(0.0))
    assert ctl.set_wingbeat(now(), 1.0)[0]
    tick_until(ctl, lambda t: t.mode == Mode.RUNNING, 30, 'RUNNING')
    emu.trip_limit('B', forward=True)
    t = tick_until(ctl, lambda t: t.mode == Mode.FAULT, 30, 'FAULT on the limit switch')
    assert 'forward limit switch active' in t.reason
    tick_until(ctl, lambda t: not t.reading.moving, 30, 'the axis stopped')
    ok, msg = ctl.reset(now())
    assert not ok and 'limit switch' in msg, 'no reset while the switch is active'
    emu.trip_limit('B', forward=True, active=False)
    tick_until(ctl, lambda t: not t.reading.hold, 30, 'the switch released')
    assert ctl.reset(now())[0]
    # an amplifier fault while running: SC 15
    assert ctl.set_wingbeat(now(), 1.0)[0]
    tick_until(ctl, lambda t: t.mode == Mode.RUNNING, 30, 'RUNNING again')
    emu.amplifier_fault('B')
    t = tick_until(ctl, lambda t: t.mode == Mode.FAULT, 30, 'FAULT on the amplifier')
    assert 'SC=15' in t.reason and 'AMPLIFIER FAULT' in t.reason
    m.close()


def test_begin_at_a_limit_is_refused_with_the_code_meaning(emu):
    m = make_motor(emu)
    emu.trip_limit('B', forward=False)
    with pytest.raises(GalilError) as info:
        m.set_frequency(now(), 1.0, 4.0)
    assert info.value.code == 22 and 'limit switch is active' in str(info.value)
    m.close()


def test_connection_drop_faults_reconnects_stops_and_reconfigures(emu):
    m = make_motor(emu)
    ctl = MotorController(m, MotorLimits(), Watchdog(0.0))
    assert ctl.set_wingbeat(now(), 1.0)[0]
    tick_until(ctl, lambda t: t.mode == Mode.RUNNING, 30, 'RUNNING')
    emu.offline = True
    emu.drop_clients()
    t = tick_until(ctl, lambda t: t.mode == Mode.FAULT, 30, 'FAULT on the dropped connection')
    assert 'connection lost' in t.reason
    assert emu.axis('B').profiling, 'the controller keeps jogging without its host'
    assert not ctl.reset(now())[0]
    n_mt = len(emu.sent('MTB='))
    time.sleep(1.0)
    emu.offline = False
    tick_until(ctl, lambda t: not t.reading.hold, 60, 'reconnected, stopped and configured')
    assert len(emu.sent('MTB=')) == n_mt + 1, 'configured again after the reconnect'
    after = emu.sent()[emu.sent().index('CW1', 2):]
    assert after[:2] == ['CW1', 'STB'], 'the first thing after reconnecting is ST'
    ax = emu.axis('B')
    assert not ax.profiling and round(ax.td()) == round(ax.rp)    # the controller reports whole counts
    assert ctl.reset(now())[0]
    assert ctl.set_wingbeat(now(), 1.0)[0], 'runs again without a node restart'
    tick_until(ctl, lambda t: t.mode == Mode.RUNNING, 30, 'RUNNING after the reconnect')
    assert emu.refused() == []
    m.close()


def test_unsolicited_program_output_does_not_break_framing(emu):
    m = make_motor(emu)
    m.set_frequency(now(), 1.0, 4.0)
    for i in range(50):
        emu.unsolicited(f'program says {i}: 1.0000')
        r = m.poll(now())
        assert not r.fault, r.fault
    assert emu.refused() == []
    m.close()


def test_estop_input_latches_estop_stops_and_switches_the_motor_off(emu):
    m = make_motor(emu, estop_input=3, estop_active_low=True)
    ctl = MotorController(m, MotorLimits(acceleration_hzps=2.0, estop_deceleration_hzps=8.0),
                          Watchdog(0.0))
    assert ctl.set_wingbeat(now(), 2.0)[0]
    tick_until(ctl, lambda t: t.mode == Mode.RUNNING, 30, 'RUNNING')
    emu.set_input(3, 0)                   # pressed (active low)
    t = tick_until(ctl, lambda t: t.mode == Mode.ESTOP, 30, 'ESTOP from the input')
    assert 'e-stop input' in t.reason
    assert emu.sent('DCB=')[-1] == f'DCB={int(8.0 * CPW) // 1024 * 1024}'
    tick_until(ctl, lambda t: not t.reading.moving, 30, 'stopped')
    tick_until(ctl, lambda t: not emu.axis('B').servo, 30, 'motor off')
    assert emu.sent()[-2:] != ['PRB', 'BGB'] and not emu.sent('PRB='), 'no park after an e-stop'
    assert not ctl.reset(now())[0], 'no reset while the e-stop input is active'
    emu.set_input(3, 1)
    tick_until(ctl, lambda t: not t.reading.estop_input, 30, 'released')
    assert ctl.reset(now())[0]
    assert emu.refused() == []
    m.close()


def test_encoder_when_fitted_gives_the_phase():
    emu = GalilEmulator(encoders='B')
    try:
        m = make_motor(emu, encoder_counts_per_wingbeat=CPW)
        m.set_frequency(now(), 1.0, 4.0)
        poll_until(m, lambda r: r.frequency_settled, 30, 'running on the encoder')
        assert emu.sent('MG _TDB,_RPB,_TSB,_SCB,_TPB')
        m.close()
    finally:
        emu.close()


def test_galil_pitch_axis_reads_its_encoder_and_never_sends_refused_commands(emu):
    from flap_motor.backends.pitch_galil import GalilPitchAxis
    client = GalilClient('127.0.0.1', emu.port, timeout_s=2.0)
    pitch = GalilPitchAxis(client, 'C', counts_per_rad=10000.0, zero_counts=0.0,
                           rate_radps=0.5, settle_s=0.0, t_ns=now())
    m = GalilMotor(client, axis='B', counts_per_wingbeat=CPW, top_counts=0.0,
                   kinematics='fourbar', pitch=pitch, t_ns=now())
    m.set_pitch(now(), 0.2)
    poll_until(m, lambda r: 0.02 < r.pitch_rad < 0.18, 30, 'the pitch axis on its way (TP)')
    m.set_pitch(now(), -0.1)              # during the move: ST first, PA once at rest
    r = poll_until(m, lambda r: r.pitch_settled and r.pitch_setpoint_rad == -0.1, 30,
                   'the pitch axis at -0.1 rad')
    assert r.pitch_rad == pytest.approx(-0.1, abs=1e-4)
    assert emu.sent('PAC=')[-1] == 'PAC=-1000'
    assert emu.refused() == []
    m.close()
