"""tunnel_node (sim and manual backends) as a real process over DDS."""
import math

import pytest

from rosproc import NodeProcess, Probe, wait_for

from flap_common.ros import qos
from flap_msgs.msg import TunnelState
from flap_msgs.srv import SetWindSpeed
from std_srvs.srv import Trigger


def test_sim_tunnel_spins_up_and_refuses_out_of_range():
    params = {'sim.tau_s': 0.3, 'temperature_k': 300.0, 'pressure_pa': 95000.0,
              'watchdog_timeout_s': 0.0}   # no lease holder in this test
    with NodeProcess('flap_motor', 'tunnel_node', params) as node, Probe('tunnel_probe') as probe:
        states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
        wait_for(lambda: states, 30, '/tunnel/state')
        assert states[-1].air_density_kgpm3 == pytest.approx(95000.0 / (287.05 * 300.0), rel=1e-9)
        for u, words in ((6.5, 'max_wind_speed_mps'), (math.nan, 'finite'), (-1.0, 'below 0')):
            resp = probe.call(SetWindSpeed, '/tunnel/set_wind_speed', SetWindSpeed.Request(wind_speed_mps=u))
            assert not resp.success and words in resp.message
        assert states[-1].wind_speed_setpoint_mps == 0.0 and states[-1].wind_speed_mps == 0.0
        assert probe.call(SetWindSpeed, '/tunnel/set_wind_speed',
                          SetWindSpeed.Request(wind_speed_mps=4.0)).success
        wait_for(lambda: states[-1].wind_speed_setpoint_mps == 4.0, 30, 'setpoint')
        assert not states[-1].at_setpoint or states[-1].wind_speed_mps > 3.9
        wait_for(lambda: states[-1].at_setpoint, 30, 'at_setpoint')
        # at_setpoint is the fan's own state (within the 0.05 m/s band); a reading adds the air's
        # wander (peak 0.34 % at the default rms 0.15 %) and the instrument's noise (rms 0.1 %, 4 sigma)
        assert states[-1].wind_speed_mps == pytest.approx(4.0, abs=0.05 + 4.0 * (0.0034 + 0.004))
        n = len(states)
        wait_for(lambda: len(states) >= n + 30, 30, '30 more states')
        settled = [s.wind_speed_mps for s in states[n + 20:n + 30]]       # > 3 tau later: the lag is in
        assert sum(settled) / 10 == pytest.approx(4.0, abs=4.0 * (0.0034 + 0.004 * 4 / math.sqrt(10)))
        n = len(states)
        node.proc.send_signal(2)
        assert node.wait(20) == 0
        # the states the node published while it ramped down may still be in flight
        wait_for(lambda: states[-1].wind_speed_mps < 0.5 * 4.0, 10, 'the fan ramped down on shutdown')
        assert states[-1].wind_speed_setpoint_mps == 0.0
        assert len(states) > n and 'ramping the fan down' in node.log()


def test_manual_tunnel_waits_for_confirmation():
    with NodeProcess('flap_motor', 'tunnel_node', {'backend': 'manual', 'wind_source': 'operator'}) as node, \
            Probe('tunnel_probe_manual') as probe:
        states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
        wait_for(lambda: states, 30, '/tunnel/state')
        resp = probe.call(SetWindSpeed, '/tunnel/set_wind_speed', SetWindSpeed.Request(wind_speed_mps=3.0))
        assert resp.success and '/tunnel/confirm' in resp.message
        wait_for(lambda: states[-1].wind_speed_setpoint_mps == 3.0, 30, 'setpoint')
        assert not states[-1].at_setpoint and math.isnan(states[-1].wind_speed_mps)
        assert states[-1].wind_speed_source == 'operator'
        assert 'OPERATOR' in node.log()
        resp = probe.call(Trigger, '/tunnel/confirm', Trigger.Request())
        assert resp.success and 'confirmed' in resp.message
        wait_for(lambda: states[-1].at_setpoint, 30, 'at_setpoint after confirm')
        assert states[-1].wind_speed_mps == 3.0


def test_wind_source_speed_runs_on_the_measured_speed_topic():
    """wind_source speed: the tunnel program's bridge publishes geometry_msgs/Vector3Stamped on
    /tunnel/measured_speed (vector.x [m/s]); the sim stands in for that bridge when asked."""
    params = {'sim.tau_s': 0.3, 'wind_source': 'speed', 'sim.publish_measured_speed': True,
              'watchdog_timeout_s': 0.0}
    with NodeProcess('flap_motor', 'tunnel_node', params), Probe('speed_probe') as probe:
        from geometry_msgs.msg import Vector3Stamped
        states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
        speeds = probe.collect(Vector3Stamped, '/tunnel/measured_speed', qos.STATE)
        wait_for(lambda: states and states[-1].fault == '', 30, 'a measured speed')
        assert states[-1].wind_speed_source == 'speed'
        assert probe.call(SetWindSpeed, '/tunnel/set_wind_speed',
                          SetWindSpeed.Request(wind_speed_mps=3.0)).success
        wait_for(lambda: states[-1].wind_speed_setpoint_mps == 3.0 and states[-1].at_setpoint, 30,
                 'at_setpoint on the measured speed')
        assert states[-1].wind_speed_mps == pytest.approx(3.0, abs=0.05)
        wait_for(lambda: speeds and abs(speeds[-1].vector.x - 3.0) < 0.05, 30,
                 'the sim bridge publishing the speed')


def test_wind_source_speed_without_a_publisher_says_what_is_missing():
    params = {'wind_source': 'speed', 'watchdog_timeout_s': 0.0}
    with NodeProcess('flap_motor', 'tunnel_node', params), Probe('nospeed_probe') as probe:
        states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
        wait_for(lambda: states, 30, '/tunnel/state')
        assert 'nothing on /tunnel/measured_speed' in states[-1].fault
        assert math.isnan(states[-1].wind_speed_mps) and not states[-1].at_setpoint
