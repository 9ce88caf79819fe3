"""Limits, watchdog lease, modes and the controller (sim backend) without ROS."""
import math

import pytest

from flap_motor.backends.sim_motor import SimMotor
from flap_motor.backends.sim_pitch import SimPitchArm
from flap_motor.controller import MotorController
from flap_motor.limits import LimitError, MotorLimits, TunnelLimits
from flap_motor.state_machine import Mode
from flap_motor.watchdog import Watchdog

NS = 1_000_000_000


@pytest.mark.parametrize('value, words', [
    (math.nan, 'not a finite number'), (math.inf, 'not a finite number'),
    (-0.1, 'below 0 Hz'), (5.01, 'max_frequency_hz = 5.0'), ('fast', 'not a number')])
def test_frequency_refusals_name_the_limit(value, words):
    with pytest.raises(LimitError, match=words):
        MotorLimits().check_frequency(value)


def test_frequency_and_pitch_boundaries_accepted():
    lim = MotorLimits()
    assert lim.check_frequency(0.0) == 0.0 and lim.check_frequency(5.0) == 5.0
    assert lim.check_pitch(math.radians(17.0) - 1e-12) == pytest.approx(math.radians(17.0))
    with pytest.raises(LimitError, match='pitch range'):
        lim.check_pitch(math.radians(17.01))
    with pytest.raises(LimitError, match='pitch range'):
        lim.check_pitch(math.radians(-17.01))
    with pytest.raises(LimitError, match='finite'):
        lim.check_pitch(math.nan)


def test_wind_limits():
    lim = TunnelLimits()
    assert lim.check_wind_speed(6.0) == 6.0
    for bad, words in ((6.2, 'max_wind_speed_mps = 6.0'), (-1, 'below 0'), (math.nan, 'finite')):
        with pytest.raises(LimitError, match=words):
            lim.check_wind_speed(bad)


def test_inconsistent_limits_refused():
    with pytest.raises(LimitError, match='estop_deceleration_hzps'):
        MotorLimits(acceleration_hzps=5.0, estop_deceleration_hzps=1.0)
    with pytest.raises(LimitError, match='pitch_min_rad < pitch_max_rad'):
        MotorLimits(pitch_min_rad=0.2, pitch_max_rad=0.1)


def test_watchdog_lease():
    wd = Watchdog(1.0)
    assert not wd.expired(100 * NS), 'not armed: never expires'
    wd.arm(0)
    assert not wd.expired(NS)
    assert wd.expired(NS + 1)
    wd.feed(NS)
    assert not wd.expired(2 * NS) and wd.expired(2 * NS + 1)
    wd.disarm()
    assert not wd.expired(10 * NS)
    off = Watchdog(0.0)
    off.arm(0)
    assert not off.enabled and not off.expired(10 ** 6 * NS)
    with pytest.raises(ValueError, match='watchdog_timeout_s'):
        Watchdog(-1.0)


def controller(timeout=1.0, kin='sinusoid'):
    lim = MotorLimits(acceleration_hzps=4.0, estop_deceleration_hzps=20.0)
    motor = SimMotor(0, kin, SimPitchArm(0, lim.pitch_rate_radps, 0.2))
    return MotorController(motor, lim, Watchdog(timeout))


def run_to(ctl, t_end, t0=0, step=8_000_000):
    t, tick = t0, None
    while t < t_end:
        t = min(t + step, t_end)
        tick = ctl.tick(t)
    return tick


def test_refused_request_moves_nothing():
    ctl = controller()
    for f in (math.nan, 7.0, -1.0):
        ok, msg = ctl.set_wingbeat(0, f)
        assert not ok and msg
    ok, msg = ctl.set_pitch(0, math.radians(30))
    assert not ok and 'pitch range' in msg
    tick = run_to(ctl, 2 * NS)
    r = tick.reading
    assert r.frequency_hz == 0 and r.frequency_setpoint_hz == 0 and r.pitch_setpoint_rad == 0
    assert tick.mode == Mode.IDLE and not r.crossings


def test_watchdog_stops_the_wings_and_heartbeats_keep_them_going():
    ctl = controller(timeout=1.0)
    assert ctl.set_wingbeat(0, 3.0)[0]
    t = 0
    while t < 4 * NS:                       # heartbeats every 0.5 s: keeps flapping
        t += 8_000_000
        if t % (NS // 2) < 8_000_000:
            ctl.heartbeat(t)
        tick = ctl.tick(t)
    assert tick.mode == Mode.RUNNING and tick.reading.frequency_hz == 3.0
    last_beat = t
    stopped_at = None
    while t < 9 * NS:                       # heartbeats stop
        t += 8_000_000
        tick = ctl.tick(t)
        if tick.reading.frequency_setpoint_hz == 0 and stopped_at is None:
            stopped_at = t
            assert any('watchdog' in text for _, text in tick.logs)
    assert stopped_at is not None
    assert (stopped_at - last_beat) / NS == pytest.approx(1.0, abs=0.6)
    assert tick.reading.frequency_hz == 0 and tick.mode == Mode.IDLE


def test_estop_latches_until_reset_when_stopped():
    ctl = controller(timeout=0.0)
    assert ctl.set_wingbeat(0, 4.0)[0]
    run_to(ctl, 2 * NS)
    ok, _ = ctl.estop(2 * NS)
    assert ok
    tick = ctl.tick(2 * NS + 50_000_000)
    assert tick.mode == Mode.ESTOP and tick.reading.frequency_hz > 0
    ok, msg = ctl.reset(2 * NS + 50_000_000)
    assert not ok and 'still moving' in msg
    ok, msg = ctl.set_wingbeat(2 * NS + 60_000_000, 1.0)
    assert not ok and 'ESTOP' in msg and '/motor/reset' in msg
    tick = run_to(ctl, 3 * NS, t0=2 * NS + 50_000_000)   # 4 Hz / 20 Hz/s = 0.2 s
    assert tick.reading.frequency_hz == 0 and tick.mode == Mode.ESTOP
    assert ctl.reset(3 * NS)[0]
    assert ctl.tick(3 * NS + 1).mode == Mode.IDLE
    assert ctl.set_wingbeat(3 * NS + 2, 1.0)[0]


def test_pitch_moves_at_its_rate_then_settles():
    ctl = controller()
    target = math.radians(10)
    assert ctl.set_pitch(0, target)[0]
    travel_s = target / MotorLimits().pitch_rate_radps     # 2 s at 5 deg/s
    tick = run_to(ctl, int(travel_s / 2 * NS))
    assert tick.reading.pitch_rad == pytest.approx(target / 2, rel=1e-3)
    assert not tick.reading.pitch_settled and tick.mode == Mode.RAMPING
    tick = run_to(ctl, int((travel_s + 0.1) * NS), t0=int(travel_s / 2 * NS))
    assert tick.reading.pitch_rad == target and not tick.reading.pitch_settled
    tick = run_to(ctl, int((travel_s + 0.3) * NS), t0=int((travel_s + 0.1) * NS))
    assert tick.reading.pitch_settled and tick.mode == Mode.IDLE
