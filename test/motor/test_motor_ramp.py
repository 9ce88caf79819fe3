"""The phase integrator against closed-form solutions derived here."""
import math
import random

import numpy as np

import pytest

from flap_common.kinematics import extrapolate_phase, extrapolate_ramp, midstroke_phases, theta_of_phase, TWO_PI
from flap_motor.ramp import NS, PARK_FROM_REST_HZ, PhaseIntegrator


def run(pi, t_end_ns, step_ns=7_000_000, t_start_ns=0):
    out, t = [], t_start_ns
    while t < t_end_ns:
        t = min(t + step_ns, t_end_ns)
        out += pi.advance(t)
    return out


def test_ramp_from_rest_wingbeat_instants_closed_form():
    a, f = 2.0, 3.0
    pi = PhaseIntegrator(0, phase_rad=0.5 * math.pi)   # starts at 1/4 cycle
    pi.command(0, f, a)
    beats = run(pi, 5 * NS)
    t_ramp = f / a
    c_ramp = 0.25 + 0.5 * a * t_ramp ** 2
    for b in beats:
        n = b.index      # cycle count reached = index (started between 0 and 1)
        if n <= c_ramp:
            expect = math.sqrt(2 * (n - 0.25) / a)
        else:
            expect = t_ramp + (n - c_ramp) / f
        assert b.t_ns / NS == pytest.approx(expect, abs=2e-9)
    steady = [b.period_s for b in beats if b.t_ns / NS > t_ramp + 1 / f]
    assert steady and all(p == pytest.approx(1 / f, abs=2e-9) for p in steady)


def test_chunking_does_not_change_wingbeats():
    """Random poll intervals and a re-command mid-run: same wingbeats as fine 1 ms polling."""
    def beats(steps):
        pi = PhaseIntegrator(0)
        pi.command(0, 4.5, 3.0)
        t, out, recommanded = 0, [], False
        for s in steps:
            if not recommanded and t + s >= 2 * NS:
                out += pi.advance(2 * NS)
                pi.command(2 * NS, 1.5, 3.0)
                recommanded = True
            t += s
            out += pi.advance(t)
        return [(b.index, b.t_ns) for b in out]
    rnd = random.Random(1)
    steps = [rnd.randint(1, 30_000_000) for _ in range(400)]
    total = sum(steps)
    fine = beats([1_000_000] * (total // 1_000_000) + [total % 1_000_000])
    coarse = beats(steps)
    assert len(fine) > 8
    assert [i for i, _ in coarse] == list(range(1, len(coarse) + 1)), 'no missed or doubled beats'
    assert coarse == fine


@pytest.mark.parametrize('kin', ['sinusoid', 'fourbar'])
def test_stop_parks_the_wings_at_midstroke(kin):
    parks = [p / TWO_PI for p in midstroke_phases(kin)]
    for f, t_stop in [(3.0, 2.0), (0.3, 1.3), (5.0, 3.33)]:
        pi = PhaseIntegrator(0, phase_rad=midstroke_phases(kin)[0])
        pi.command(0, f, 2.0)
        run(pi, int(t_stop * NS))
        arrival = pi.command(int(t_stop * NS), 0.0, 2.0, park=parks)
        st_now = pi.state(int(t_stop * NS))
        # bounded: the direct ramp plus at most one extra half wingbeat manoeuvre
        assert (arrival / NS - t_stop) <= st_now.frequency_hz / 2.0 + 2 * math.sqrt(0.5 / 2.0) + 1e-6
        run(pi, arrival + NS, t_start_ns=int(t_stop * NS))
        st = pi.state(arrival + NS)
        assert st.frequency_hz == 0.0
        assert float(theta_of_phase(st.phase_rad, 0.5, kin)) == pytest.approx(0.0, abs=1e-6)
        # frequency never negative and never above the previous speed on the way down
        t = int(t_stop * NS)
        while t < arrival:
            s = pi.state(t)
            assert -1e-9 <= s.frequency_hz <= max(f, math.sqrt(0.5 * 2.0)) + 1e-9
            t += 5_000_000


def test_estop_without_park_stops_at_its_rate():
    pi = PhaseIntegrator(0)
    pi.command(0, 4.0, 2.0)
    run(pi, 3 * NS)
    arrival = pi.command(3 * NS, 0.0, 10.0)
    assert (arrival - 3 * NS) / NS == pytest.approx(0.4, abs=1e-9)
    assert pi.state(arrival).frequency_hz == 0.0


def test_state_extrapolation_is_exact_within_a_segment():
    """What the DAQ sim does: extrapolate phase from one WingState to a later instant."""
    pi = PhaseIntegrator(0)
    pi.command(0, 5.0, 1.5)
    s0 = pi.state(int(0.7 * NS))
    s1 = pi.state(int(2.9 * NS))
    predicted = extrapolate_phase(s0.phase_rad, s0.frequency_hz, s0.frequency_rate_hzps, 2.2)
    assert math.remainder(predicted - s1.phase_rad, TWO_PI) == pytest.approx(0.0, abs=1e-9)


def test_a_late_ramp_state_extrapolated_past_the_setpoint_holds_there():
    """The DAQ sim under load: the last WingState it has is from inside the ramp, the samples
    are after the motor reached its setpoint. Capped at the setpoint the phase stays exact;
    uncapped it runs ahead (the phase error a loaded machine showed)."""
    pi = PhaseIntegrator(0)
    pi.command(0, 3.0, 10.0)                     # reaches 3 Hz at 0.3 s
    s0 = pi.state(int(0.1 * NS))
    for t in (0.25, 0.31, 0.5, 2.0):              # (at the arrival instant itself the rate is a convention)
        s1 = pi.state(int(t * NS))
        ph, f, rate = extrapolate_ramp(s0.phase_rad, s0.frequency_hz, s0.frequency_rate_hzps,
                                       np.array([t - 0.1]), s0.target_hz)
        assert math.remainder(float(ph[0]) - s1.phase_rad, TWO_PI) == pytest.approx(0.0, abs=1e-9), t
        assert float(f[0]) == pytest.approx(s1.frequency_hz, abs=1e-12)
        assert float(rate[0]) == pytest.approx(s1.frequency_rate_hzps, abs=1e-12)
    late = extrapolate_phase(s0.phase_rad, s0.frequency_hz, s0.frequency_rate_hzps, 1.9)
    assert abs(math.remainder(late - pi.state(2 * NS).phase_rad, TWO_PI)) > 0.1


def test_a_park_never_runs_the_wings_faster_than_before_the_stop():
    """A stop right after a start (the wings still slow) once went through 2.04 Hz under a
    2 Hz limit: the short move onto the park position was a triangle peaking at sqrt(gap * rate)."""
    for k in range(200):
        pi = PhaseIntegrator(0)
        pi.command(0, 1.5, 10.0)
        t_stop = int((0.01 + k * 0.0007) * NS)         # stopped while ramping up, 0.1-1.5 Hz
        f_stop = pi.state(t_stop).frequency_hz
        parks = tuple(p / TWO_PI for p in midstroke_phases('sinusoid'))
        arrival = pi.command(t_stop, 0.0, 10.0, park=parks)
        fmax = max(pi.state(t).frequency_hz for t in range(t_stop, arrival + 1, NS // 500))
        assert fmax <= f_stop + 1e-9, (k, f_stop, fmax)
        end = pi.state(arrival + NS // 10)
        assert end.frequency_hz == 0.0
        assert min(abs(math.remainder(end.cycles - p, 1.0)) for p in parks) < 1e-6


def test_a_park_from_rest_crawls_onto_the_park_position():
    """At rest off a park position (e.g. after an e-stop coasted the wings), the move onto it
    once was a triangle peaking at sqrt(gap * rate): 3 Hz at 10 Hz/s for nearly a cycle."""
    parks = tuple(p / TWO_PI for p in midstroke_phases('sinusoid'))
    for start in (0.01, 0.3, 0.49, 0.74, 0.99):
        pi = PhaseIntegrator(0, phase_rad=start * TWO_PI)
        arrival = pi.command(0, 0.0, 10.0, park=parks)
        fmax = max(pi.state(t).frequency_hz for t in range(0, arrival + 1, NS // 500))
        assert fmax <= PARK_FROM_REST_HZ + 1e-9, (start, fmax)
        end = pi.state(arrival + NS // 10)
        assert end.frequency_hz == 0.0
        assert min(abs(math.remainder(end.cycles - p, 1.0)) for p in parks) < 1e-6, start


def test_negative_or_nan_target_rejected():
    pi = PhaseIntegrator(0)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError):
            pi.command(0, bad, 2.0)
