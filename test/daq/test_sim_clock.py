"""The sim's own device clock (issue 21), its trigger and pitot inputs, and the hidden stroke
phase offset (issue 22), on the backend alone: blocks are generated with injected arrivals."""
import math

import numpy as np
import pytest

from flap_common.rig import Rig
from flap_daq.backends.sim import SimBackend, WingSample
from flap_daq.pitot import PitotChannel
from flap_daq.tare import TareCollector

T0 = 1_800_000_000 * 10**9
FS = 9000.0


def feed(sim, seconds, jitter_s=0.005, read=273, seed=2):
    """Blocks as read_block would deliver them: each ``jitter`` after its last sample."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(int(seconds * FS / read)):
        first = k * read
        arrival = sim.sample_time_ns(first + read - 1) + int(rng.uniform(0, jitter_s) * 1e9)
        b = sim.generate(first, read, arrival_ns=arrival)
        true = np.array([sim.sample_time_ns(first), sim.sample_time_ns(first + read - 1)])
        out.append((first, b, true))
    return out


@pytest.mark.parametrize('enabled', [True, False])
def test_a_drifting_sim_is_stamped_at_its_true_host_times_by_the_clock_model(enabled):
    sim = SimBackend(FS, 33, clock_ns=lambda: T0, clock_drift_ppm=3000.0,
                     clock_start_latency_s=0.05, delivery_jitter_s=0.005)
    sim.clock_options = {'enabled': enabled}
    sim.start()
    assert sim.sample_time_ns(9000) == pytest.approx(T0 + 1e9 / 1.003, abs=1)
    errs = [np.max(np.abs(b.stamps_ns()[[0, -1]] - true)) / 1e9
            for first, b, true in feed(sim, 50) if first > 30 * FS]
    if enabled:
        assert max(errs) < 1e-3
        assert sim.clock.status().drift_ppm == pytest.approx(3000, rel=0.02)
    else:   # the naive stamps: 50 ms late at start, then 3 ms/s behind the device
        assert max(errs) > 0.05 + 0.003 * 45


def test_the_physics_runs_at_the_true_host_time():
    """The wing phase of a sample is that of its true time, whatever its stamp."""
    sim = SimBackend(FS, 33, clock_ns=lambda: T0, clock_drift_ppm=3000.0)
    sim.start()
    sim.add_wing_state(WingSample(T0, 0.0, 5.0, 0.0, math.pi / 6, 'sinusoid', 0.0))
    k = np.array([90_000])
    t_true = np.array([sim.sample_time_ns(90_000)])
    ph = sim.wing_kinematics(t_true)[3]
    assert ph[0] == pytest.approx(2 * np.pi * 5.0 * (t_true[0] - T0) / 1e9)
    assert (t_true[0] - T0) - k[0] / FS * 1e9 == pytest.approx(-1e9 * 10 * 0.003 / 1.003, abs=1)


def test_the_stroke_phase_offset_moves_the_true_top_of_stroke_after_the_reported_one():
    rig = Rig()
    sim = SimBackend(FS, 33, clock_ns=lambda: T0, stroke_phase_offset_deg=37.0)
    sim.start()
    f = 4.0
    sim.add_wing_state(WingSample(T0, 0.0, f, 0.0, rig.amplitude_rad, 'sinusoid', 0.0))
    # the motor reports phase 0 (its wingbeat) at T0; the wing reaches its top 37 deg later
    t_top = T0 + int(round(37.0 / 360.0 / f * 1e9))
    theta = sim.wing_kinematics(np.array([T0, t_top]))[0]
    assert theta[1] == pytest.approx(rig.amplitude_rad, abs=1e-6)
    assert theta[0] == pytest.approx(rig.amplitude_rad * math.cos(math.radians(-37.0)), abs=1e-9)


def test_the_trigger_input_is_high_from_start_to_end_at_the_true_times():
    sim = SimBackend(FS, 33, clock_ns=lambda: T0, trigger=True)
    sim.start()
    t1, t2 = sim.sample_time_ns(1000) + 1, sim.sample_time_ns(5000) + 1
    sim.set_trigger(True, t1)
    sim.set_trigger(False, t2)
    b = sim.generate(0, 9000)
    high = np.flatnonzero(b.aux['trigger'] > 2.5)
    assert high[0] == 1001 and high[-1] == 5000 and high.size == 4000
    assert 'pitot' not in b.aux


def test_the_pitot_input_reads_the_sim_tunnel_and_a_wind_off_tare_zeroes_it():
    sim = SimBackend(FS, 33, clock_ns=lambda: T0, pitot_v_per_pa=0.01, pitot_zero_v=0.02)
    sim.start()
    b = sim.generate(0, 900)
    pit = PitotChannel('ai7', 100.0)
    assert pit.pressure_pa(b.aux['pitot']) == pytest.approx(2.0, abs=0.05)   # the zero offset
    tare = TareCollector(500, not_before_ns=int(b.stamps_ns()[100]))
    pit.feed_tare(tare, b.aux['pitot'], b.stamps_ns())
    tare.feed(b.data, b.stamps_ns())
    assert not pit.tared(tare, wind_on=None)                  # unknown wind: the zero is kept
    assert pit.zero_v == 0.0
    tare = TareCollector(500, not_before_ns=int(b.stamps_ns()[100]))
    pit.feed_tare(tare, b.aux['pitot'], b.stamps_ns())
    tare.feed(b.data, b.stamps_ns())
    assert pit.tared(tare, wind_on=False) and pit.zero_v == pytest.approx(0.02, abs=2e-4)
    sim.set_tunnel(10.0, 1.2)
    b = sim.generate(900, 900)
    assert pit.pressure_pa(b.aux['pitot']) == pytest.approx(0.5 * 1.2 * 100, abs=0.05)
