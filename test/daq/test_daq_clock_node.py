"""daq_node as a real process (issue 21, parts of 22): the clock fields of /ft/status and
/diagnostics, the sim's trigger input on /ft/analog against the commanded window, and the pitot
channel driving tunnel_node's wind_source pitot."""
import math
import time

import numpy as np
import pytest

from rosproc import NodeProcess, Probe, wait_for

from flap_common.ros import qos


@pytest.fixture(scope='module')
def probe():
    p = Probe('daq_clock_probe')
    yield p
    p.close()


def test_a_drifting_sim_reports_its_drift_in_status_and_diagnostics(probe):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from flap_msgs.msg import DaqStatus
    status = probe.collect(DaqStatus, '/ft/status', qos.STATE)
    diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
    params = {'sim.clock_drift_ppm': 3000.0, 'sim.delivery_jitter_s': 0.005,
              'sim.clock_start_latency_s': 0.05}
    with NodeProcess('flap_daq', 'daq_node', params) as node:
        wait_for(lambda: any(s.clock_event and math.isfinite(s.clock_drift_ppm)
                             and abs(s.clock_drift_ppm - 3000) < 300 for s in status), 90,
                 'DaqStatus.clock_drift_ppm within 10 % of 3000 and a clock event')
        wait_for(lambda: any(st.level == DiagnosticStatus.WARN and 'drift' in st.message
                             for d in diags for st in d.status), 20, 'the drift WARN')
        assert node.alive(), node.log()
    s = [s for s in status if s.clock_event][-1]
    assert s.clock_model and 'beyond 500 ppm' in s.clock_event
    assert s.measured_rate_hz == pytest.approx(9000 * 1.003, rel=3e-4)
    assert 0 < s.clock_latency_s < 0.2 and s.clock_residual_s < 0.05 and s.clock_steps == 0
    # the naive stamps would be 50 ms late and 3 ms/s more: what the model corrected
    assert s.clock_offset_s < -0.05
    keys = {v.key for d in diags for st in d.status for v in st.values}
    assert {'clock_drift_ppm', 'clock_offset_s', 'clock_latency_s', 'clock_residual_s'} <= keys
    assert s.ok


def test_the_sim_trigger_edges_are_the_commanded_window_within_a_sample(probe):
    from flap_msgs.msg import AnalogBlock, DaqStatus, TrialEvent
    analog = probe.collect(AnalogBlock, '/ft/analog', qos.blocks(33.0))
    status = probe.collect(DaqStatus, '/ft/status', qos.STATE)
    pub = probe.node.create_publisher(TrialEvent, '/sweep/events', qos.EVENTS)
    with NodeProcess('flap_daq', 'daq_node', {'sim.trigger': True}) as node:
        wait_for(lambda: len(analog) > 30 and len(status) > 3, 60, '/ft/analog')
        assert status[-1].trigger_channel == 'sim'
        # the node must have matched our publisher, or the events are lost (a loaded machine
        # takes seconds to discover it)
        wait_for(lambda: pub.get_subscription_count() >= 1, 60, 'daq_node subscribed to /sweep/events')
        t1 = time.time_ns() + 1_000_000_000
        t2 = t1 + 1_500_000_000
        for event, t in ((TrialEvent.START, t1), (TrialEvent.END, t2)):
            msg = TrialEvent()
            msg.event = event
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 10**9)
            msg.spec.trial_id = 'trig'
            pub.publish(msg)
        wait_for(lambda: analog and analog[-1].header.stamp.sec * 10**9 > t2 + 500_000_000, 60,
                 'the trigger window recorded')
        assert node.alive(), node.log()
    t, v = [], []
    for m in analog:
        assert list(m.channels) == ['trigger:sim']
        n = len(m.volts)
        t0 = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        t.append(t0 + np.round(np.arange(n) * (1e9 / m.sample_rate_hz)).astype(np.int64))
        v.append(np.asarray(m.volts))
    t, v = np.concatenate(t), np.concatenate(v)
    high = v > 2.5
    edges = np.flatnonzero(np.diff(high.astype(int)))
    assert len(edges) == 2, edges
    rise, fall = t[edges[0] + 1], t[edges[1] + 1]
    period = 1e9 / 9000
    print(f'trigger edges vs events: {(rise - t1) / 1e3:+.1f} us, {(fall - t2) / 1e3:+.1f} us')
    # the sim raises the input at the commanded device time; the samples carry the clock model's
    # estimate of it, whose error on a loaded machine is the model's latency floor (0.13 ms, 1.1
    # samples, seen in CI; test_clock_model bounds it); a misplaced edge would be a block (30 ms) off
    tol = max(period, 500_000)
    assert abs(rise - t1) <= tol and abs(fall - t2) <= tol


def test_the_pitot_channel_drives_tunnel_node_wind_source_pitot(probe):
    from flap_msgs.msg import DaqStatus, TunnelState
    from flap_msgs.srv import SetWindSpeed
    from sensor_msgs.msg import FluidPressure
    from std_srvs.srv import Trigger
    q = probe.collect(FluidPressure, '/tunnel/dynamic_pressure', qos.STATE)
    tunnel = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
    status = probe.collect(DaqStatus, '/ft/status', qos.STATE)
    daq_p = {'pitot.channel': 'ai7', 'pitot.pa_per_v': 100.0, 'tare_samples': 900}
    tun_p = {'backend': 'sim', 'wind_source': 'pitot', 'watchdog_timeout_s': 0.0, 'sim.tau_s': 0.1}
    with NodeProcess('flap_daq', 'daq_node', daq_p) as daq, \
            NodeProcess('flap_motor', 'tunnel_node', tun_p) as tun:
        wait_for(lambda: len(q) > 10 and len(tunnel) > 5, 60, 'pitot and tunnel state')
        # wind off: the transducer's zero offset (0.02 V = 2 Pa) is all it reads
        assert q[-1].fluid_pressure == pytest.approx(2.0, abs=0.2)
        assert tunnel[-1].wind_speed_source == 'pitot'
        for _ in range(10):     # until daq_node has heard tunnel_node say the wind is off
            resp = probe.call(Trigger, '/daq_node/tare', Trigger.Request(), timeout=30)
            assert resp.success, resp.message
            if 'pitot zeroed' in resp.message:
                break
            assert 'no /tunnel/state heard yet' in resp.message, resp.message
        zero = float(resp.message.split('pitot zeroed at ')[1].split(' ')[0])
        assert zero == pytest.approx(0.02, abs=3e-4)         # the sim transducer's offset
        n = len(q)
        wait_for(lambda: len(q) > n + 5, 10, 'pitot after the tare')
        assert abs(q[-1].fluid_pressure) < 0.2                  # zeroed at the wind-off tare
        resp = probe.call(SetWindSpeed, '/tunnel/set_wind_speed',
                          SetWindSpeed.Request(wind_speed_mps=4.0), timeout=10)
        assert resp.success, resp.message
        try:
            wait_for(lambda: abs(tunnel[-1].wind_speed_mps - 4.0) < 0.05, 30,
                     'tunnel_node measuring 4 m/s from the pitot')
        except AssertionError:
            raise AssertionError(f'{tunnel[-1]}\n{q[-1]}\n{daq.log()[-2000:]}')
        state, q_now = tunnel[-1], q[-1].fluid_pressure
        assert daq.alive() and tun.alive(), daq.log() + tun.log()
    assert state.wind_speed_source == 'pitot' and not state.fault
    assert status[-1].pitot_channel == 'ai7'
    assert q_now == pytest.approx(0.5 * state.air_density_kgpm3 * 16.0, rel=0.03)
