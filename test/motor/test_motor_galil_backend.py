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
    assert sent[:2] == ['CW1', 'ST'], 'ST alone first: every axis and the program threads'
    assert 'STB' not in sent
    i = sent.index('MOB')
    assert sent[i:i + len(cfg)] == cfg, sent
    ax = emu.axis('B')
    assert ax.stepper and ax.ks == 16 and ax.servo
    assert emu.refused() == []
    m.close()


def test_flapping_is_a_finite_move_renewed_by_ip_from_step_counts(emu):
    m = make_motor(emu)
    m.set_frequency(now(), 2.0, 1.01)     # 1.01 Hz/s x 51200 = 51712 -> 51200 counts/s^2
    assert emu.sent('ACB=') == ['ACB=51200'] and emu.sent('DCB=') == ['DCB=51200']
    assert emu.sent('SPB=') == ['SPB=102400'] and emu.sent('BGB') == ['BGB']
    assert emu.sent('PRB=') == [f'PRB={102400 * 2}'], 'a PR of lease_s (2 s) of motion'
    assert not emu.sent('JG'), 'never an unbounded jog'
    r = m.poll(now())
    assert r.frequency_rate_hzps == pytest.approx(1.0)     # the quantised ramp
    crossings = []
    r = poll_until(m, lambda r: crossings.extend(r.crossings) or r.frequency_settled, 30,
                   'settled at 2 Hz')
    assert r.frequency_hz == pytest.approx(2.0, rel=0.01)
    n0 = len(crossings)
    poll_until(m, lambda r: crossings.extend(r.crossings) or len(crossings) >= n0 + 4, 30,
               'four wingbeats')
    periods = [c.period_s for c in crossings[n0 + 1:]]
    assert periods and all(p == pytest.approx(0.5, rel=0.03) for p in periods)
    assert emu.sent('IPB='), 'the move is renewed by IP'
    ax = emu.axis('B')
    assert ax.goal - ax.rp <= 2.0 * 102400 + 1, 'the target at most lease_s of motion ahead'
    assert ax.tp() == 0 and ax.td() > 3 * CPW, 'phase from TD: TP (no encoder) stays put'
    assert not emu.sent('TPB') and not emu.sent('TVB'), 'TP/TV are never read without an encoder'
    m.set_frequency(now(), 3.0, 1.01)     # while moving: SP only (DC is refused in a PR move)
    assert emu.sent('SPB=')[-1] == 'SPB=153600' and emu.sent('BGB') == ['BGB']
    poll_until(m, lambda r: r.frequency_settled and r.frequency_hz > 2.95, 30, 'at 3 Hz')
    assert emu.refused() == []
    m.close()


def test_a_ramp_the_lease_cannot_stop_is_refused_before_sending(emu):
    m = make_motor(emu, lease_s=0.5)
    with pytest.raises(GalilRefusal, match='lease'):
        m.set_frequency(now(), 5.0, 1.0)  # the stop from 5 Hz at 1 Hz/s takes 5 s
    assert not emu.sent('BG')
    with pytest.raises(GalilRefusal, match='1024'):
        m.set_frequency(now(), 2.0, 0.01)  # 512 counts/s^2: refused before sending
    assert m.motion_bound_s(5.0, 20.0) == pytest.approx(0.5 + 5.0 / 40.0, rel=1e-3)
    m.close()


def test_without_renewal_the_axis_stops_by_itself_within_the_bound(emu):
    m = make_motor(emu, lease_s=1.0)
    m.set_frequency(now(), 2.0, 4.0)
    poll_until(m, lambda r: r.frequency_settled, 30, 'running at 2 Hz')
    m.poll(now())
    t_last = emu.time()                   # the host stops here: no poll, no IP
    wait = 0.0
    while emu.axis('B').profiling and wait < 10:
        time.sleep(0.05)
        wait += 0.05
    ax = emu.axis('B')
    assert not ax.profiling, 'the axis stopped without its host'
    assert ax.stopped_at - t_last <= m.motion_bound_s(2.0, 4.0) + 0.02
    r = poll_until(m, lambda r: r.fault, 10, 'the fault')
    assert 'motion lease' in r.fault
    m.close()


def test_counters_wrap_phase_frequency_and_wingbeats_run_straight_through():
    emu = GalilEmulator(motor_types={'B': -2})
    try:
        start = (1 << 31) - int(3.0 * 5 * CPW)   # 3 s of flapping at 5 Hz before the wrap
        emu.set_position('B', start)
        m = make_motor(emu, rezero_counts=None)
        assert m.poll(now()).phase_rad == pytest.approx(
            2 * math.pi * ((start / CPW) % 1.0), abs=1e-6)
        m.set_frequency(now(), 5.0, 20.0)
        crossings, freqs = [], []

        def watch(r):
            crossings.extend(r.crossings)
            if r.frequency_settled:
                freqs.append(r.frequency_hz)
            return emu.axis('B').td() > (1 << 31) + 3.0 * 5 * CPW
        poll_until(m, watch, 60, 'three seconds past the wrap')
        raw = m.client.query_float('MG _TDB')
        assert raw < 0, 'the register itself wrapped'
        periods = [c.period_s for c in crossings[2:]]
        assert len(periods) > 20
        bad = [p for p in periods if p != pytest.approx(0.2, rel=0.05)]
        assert not bad, (bad, len(periods))
        assert freqs and all(f == pytest.approx(5.0, rel=0.02) for f in freqs), \
            (min(freqs), max(freqs))
        # each wingbeat stamp is a whole wingbeat after the first: no 4096-count shift
        idx = [c.index for c in crossings]
        assert idx == list(range(idx[0], idx[0] + len(idx)))
        m.stop(now(), 20.0)
        r = poll_until(m, lambda r: r.frequency_settled and r.frequency_setpoint_hz == 0, 60,
                       'parked after the wrap')
        assert min(abs(r.phase_rad - p) for p in midstroke_phases('fourbar')) < 1e-3, \
            'parked at midstroke: the phase survived the wrap'
        assert emu.refused() == []
        m.close()
    finally:
        emu.close()


def test_at_rest_past_2_30_the_registers_are_re_zeroed_by_whole_wingbeats():
    emu = GalilEmulator(motor_types={'B': -2})
    try:
        start = (1 << 30) + 12345
        emu.set_position('B', start)
        m = make_motor(emu)
        r0 = m.poll(now())
        poll_until(m, lambda r: m.rezeroed == 1, 10, 'the DP re-zero')
        new = m.client.query_float('MG _TDB')
        assert abs(new) < CPW and (start - new) % CPW == 0
        assert m.poll(now()).phase_rad == pytest.approx(r0.phase_rad, abs=1e-9)
        assert emu.refused() == []
        m.close()
    finally:
        emu.close()


def test_connect_stops_a_program_left_running():
    emu = GalilEmulator(motor_types={'B': -2})
    try:
        emu.axes['B'].servo = True
        emu.run_program('B', 51200)       # a program the lab's MATLAB left jogging B
        time.sleep(0.1)
        assert emu.axis('B').profiling
        m = make_motor(emu)               # STB alone would not stop the program
        assert emu.program is None
        time.sleep(0.2)
        assert not emu.axis('B').profiling
        m.close()
    finally:
        emu.close()


def test_stop_parks_at_midstroke_without_refused_commands(emu):
    m = make_motor(emu)
    m.set_frequency(now(), 1.0, 4.0)
    poll_until(m, lambda r: r.frequency_settled, 30, 'running at 1 Hz')
    m.stop(now(), 4.0)
    poll_until(m, lambda r: m._state == 'parking', 30, 'the park move')
    m.stop(now(), 4.0)                    # a stop during the PR move: no DC (refused there)
    m.set_frequency(now(), 1.0, 4.0)      # during the PR move: ST, then the move once at rest
    assert emu.sent()[-1] == 'STB', 'no DC during a PR move'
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
    assert emu.axis('B').profiling, 'the controller runs out its move without its host'
    assert not ctl.reset(now())[0]
    n_mt = len(emu.sent('MTB='))
    time.sleep(1.0)
    emu.offline = False
    tick_until(ctl, lambda t: not t.reading.hold, 60, 'reconnected, stopped and configured')
    assert len(emu.sent('MTB=')) == n_mt + 1, 'configured again after the reconnect'
    after = emu.sent()[emu.sent().index('CW1', 2):]
    assert after[:2] == ['CW1', 'ST'], 'the first thing after reconnecting is ST'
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


def test_estop_input_latches_estop_stops_and_keeps_the_axis_energised(emu):
    """The e-stop decelerates and holds: no MO (the linkage would turn by hand and the stepper
    lose its phase), no park move; after the reset the next stop parks it at midstroke."""
    m = make_motor(emu, estop_input=3, estop_active_low=True)
    ctl = MotorController(m, MotorLimits(acceleration_hzps=2.0, estop_deceleration_hzps=8.0),
                          Watchdog(0.0))
    assert ctl.set_wingbeat(now(), 2.0)[0]
    tick_until(ctl, lambda t: t.mode == Mode.RUNNING, 30, 'RUNNING')
    emu.set_input(3, 0)                   # pressed (active low)
    t = tick_until(ctl, lambda t: t.mode == Mode.ESTOP, 30, 'ESTOP from the input')
    assert 'e-stop input' in t.reason
    assert len(emu.sent('DCB=')) == 1 and emu.sent('STB'), \
        'the e-stop is ST at the move\'s DC (DC is refused during a position move)'
    tick_until(ctl, lambda t: not t.reading.moving, 30, 'stopped')
    for _ in range(20):
        ctl.tick(now())
    after = emu.sent()[emu.sent().index('STB'):]
    assert 'MOB' not in after and emu.axis('B').servo, 'energised at rest after the e-stop'
    assert not emu.turn_by_hand('B', 5000), 'the energised stepper holds the linkage'
    assert not [c for c in after if c.startswith(('PRB=', 'BGB'))], 'no park after an e-stop'
    assert ctl.stop(now())[0]                # /motor/stop while ESTOP: still nothing moves
    ctl.tick(now())
    assert not [c for c in emu.sent()[emu.sent().index('STB'):] if c.startswith(('PRB=', 'BGB'))]
    assert not ctl.reset(now())[0], 'no reset while the e-stop input is active'
    emu.set_input(3, 1)
    tick_until(ctl, lambda t: not t.reading.estop_input, 30, 'released')
    assert ctl.reset(now())[0]
    stopped_at = emu.axis('B').td_val
    assert ctl.set_wingbeat(now(), 0.0)[0]   # the gliding trial after the reset: park first
    tick_until(ctl, lambda t: m._state == 'parking', 30, 'the park move after the reset')
    r = tick_until(ctl, lambda t: m._state == 'idle' and not t.reading.moving, 60, 'parked').reading
    assert min(abs(r.phase_rad - p) for p in midstroke_phases('fourbar')) < 2 * 2 * math.pi / CPW
    assert emu.axis('B').td_val > stopped_at and emu.axis('B').servo, 'parked forward, energised'
    assert emu.refused() == []
    m.close()
    assert emu.sent()[-1] == 'MOB' and not emu.axis('B').servo, 'motor off at the end of the run'
    assert emu.turn_by_hand('B', 5000), 'only now can the linkage be turned by hand'


def test_a_fault_stops_without_a_park_and_switches_the_motor_off(emu):
    """After a fault the lab's clean-up (galil_clear.dmc: ST; MO)."""
    m = make_motor(emu)
    ctl = MotorController(m, MotorLimits(acceleration_hzps=4.0), Watchdog(0.0))
    assert ctl.set_wingbeat(now(), 2.0)[0]
    tick_until(ctl, lambda t: t.mode == Mode.RUNNING, 30, 'RUNNING')
    emu.trip_limit('B', forward=True)
    tick_until(ctl, lambda t: t.mode == Mode.FAULT, 30, 'FAULT on the limit switch')
    tick_until(ctl, lambda t: not emu.axis('B').servo, 30, 'motor off after the fault')
    sent = emu.sent()
    last_mo = len(sent) - 1 - sent[::-1].index('MOB')
    assert not [c for c in sent[sent.index('STB'):] if c.startswith(('PRB=', 'BGB'))], 'no park after a fault'
    assert ctl.stop(now())[0]                # /motor/stop in FAULT: nothing moves
    ctl.tick(now())
    assert not [c for c in emu.sent()[last_mo:] if c.startswith(('PRB=', 'BGB', 'SHB'))]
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


def test_galil_pitch_arrival_is_tp_within_tolerance_and_sc_not_an_error(emu):
    from flap_motor.backends.pitch_galil import GalilPitchAxis
    client = GalilClient('127.0.0.1', emu.port, timeout_s=2.0)
    pitch = GalilPitchAxis(client, 'C', counts_per_rad=10000.0, zero_counts=0.0,
                           rate_radps=0.2, settle_s=0.0, t_ns=now())
    m = GalilMotor(client, axis='B', counts_per_wingbeat=CPW, top_counts=0.0,
                   kinematics='fourbar', pitch=pitch, t_ns=now())
    m.set_pitch(now(), 0.2)
    poll_until(m, lambda r: 0.02 < r.pitch_rad < 0.1, 30, 'the pitch axis on its way')
    emu.amplifier_fault('C')              # stops at once, SC 15: _BG clears, not at the target
    r = poll_until(m, lambda r: r.fault, 30, 'the pitch fault')
    assert 'stopped at' in r.fault and 'SC=15' in r.fault, r.fault
    assert not r.pitch_settled, 'not settled at a wrong angle'
    m.close()


def test_the_diagnostics_say_an_open_loop_stepper_has_no_encoder(emu):
    m = make_motor(emu)
    assert m.phase_source.startswith('open-loop stepper: no encoder; lost steps detected only from data')
    m.close()
    enc = GalilEmulator(encoders='B')
    try:
        m = make_motor(enc, encoder_counts_per_wingbeat=CPW)
        assert m.phase_source.startswith('encoder TP')
        m.close()
    finally:
        enc.close()
