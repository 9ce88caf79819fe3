"""wind_source pitot and nothing on /tunnel/dynamic_pressure: the sweep holds and says why.

The real graph (tunnel_node wind_source:=pitot, no transducer) with a wind-off trial: before,
SET_WIND timed out and MAKE_SAFE / SET_WIND repeated while only tunnel_node's log named the
topic. Now /sweep/status is SUSPENDED with the reason, flap-sweep prints it, and once a
publisher appears the sweep resumes and completes.
"""
import textwrap

from faultrig import FaultRig
from rosproc import wait_for

PLAN = textwrap.dedent("""
    name: nopitot
    body_configs: [half]
    wings: [true]
    wind_speeds_mps: [0.0]
    frequencies_hz: [0]
    angles_deg: [0]
    gliding_window_s: 0.5
    settle: {wind_s: 0.2, pitch_s: 0.2, wingbeat_s: 0.3, tare_s: 0.3, resume_s: 0.5, rig_change_s: 0.1}
    tare: {when: once, post_trial: false}
    estimate: {wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 30, wingbeat_ramp_hz_per_s: 10,
               tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}
    """)


def test_no_pitot_holds_the_sweep_with_the_reason_and_a_publisher_resumes_it(tmp_path):
    from sensor_msgs.msg import FluidPressure
    from rclpy.qos import qos_profile_sensor_data
    rig = FaultRig(tmp_path, nodes=('tunnel', 'motor', 'daq', 'sweep'))
    rig.specs['tunnel'][2]['wind_source'] = 'pitot'
    rig.specs['sweep'][2]['recorder_confirm'] = 'auto'   # no recorder in this graph
    with rig:
        plan = tmp_path / 'plan.yaml'
        plan.write_text(PLAN)
        sweep = rig.flap_sweep(plan)
        try:
            def held() -> bool:
                s = rig.status[-1] if rig.status else None
                return s is not None and s.state == 'SUSPENDED' and 'wind not measured' in s.suspend_reason
            wait_for(held, 120, '/sweep/status SUSPENDED: wind not measured')
            reason = rig.status[-1].suspend_reason
            assert '/tunnel/dynamic_pressure' in reason and 'pitot.channel' in reason, reason
            wait_for(lambda: 'SUSPENDED: wind not measured' in rig.output(sweep), 30,
                     'flap-sweep to print why it holds')
            out = rig.output(sweep)
            assert 'waiting for the wind measurement' in out, out
            # nothing is repeated while it holds: one MAKE_SAFE, no SET_WIND retries
            n_status = len(rig.status)
            wait_for(lambda: len(rig.status) > n_status + 3, 30, 'more status while held')
            assert all(s.state == 'SUSPENDED' for s in rig.status[n_status:]), \
                [s.state for s in rig.status[n_status:]]

            node = rig.probe.node
            pub = node.create_publisher(FluidPressure, '/tunnel/dynamic_pressure', qos_profile_sensor_data)

            def publish() -> None:
                msg = FluidPressure()
                msg.header.stamp = node.get_clock().now().to_msg()
                msg.fluid_pressure = 0.0          # wind off: q = 0 Pa
                pub.publish(msg)
            node.create_timer(0.1, publish)
            code = rig.finish(sweep, timeout=180)
            assert code == 0, rig.output(sweep) + rig.logs()
            assert 'sweep done: 1 trials completed' in rig.output(sweep), rig.output(sweep)
        finally:
            if sweep.poll() is None:
                import os
                import signal
                os.killpg(sweep.pid, signal.SIGKILL)
                sweep.wait(timeout=10)
