"""A sweep with the tunnel on the ABB emulator (pitot wind): the plan completes on measured wind,
and when the sweep node is killed mid-sweep the fan's lease ramps the fan down (issue 16)."""
import math
import signal
import textwrap
import time

from abb_emulator import AbbDriveEmulator
from rosproc import NodeProcess, Probe, wait_for
from test_motor_tunnel_abb_node import TABLE, Rig

from flap_common.ros import qos
from flap_msgs.action import RunSweep
from flap_msgs.msg import TrialEvent, TunnelState
from flap_common.timeutil import stamp_to_ns

PLAN = textwrap.dedent("""
    name: {name}
    body_configs: [half]
    wings: [true]
    wind_speeds_mps: [4.0]
    frequencies_hz: {freqs}
    angles_deg: [2]
    n_wingbeats: 4
    gliding_window_s: 0.5
    settle: {{wind_s: 0.1, pitch_s: 0.1, wingbeat_s: 0.2, tare_s: 0.1, resume_s: 0.5, rig_change_s: 0.1}}
    tare: {{when: new_angle, post_trial: false}}
    estimate: {{wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 30, wingbeat_ramp_hz_per_s: 10,
                tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}}
    """)


def send_goal(client, probe, text):
    wait_for(client.server_is_ready, 60, 'the /sweep/run action server')
    wait_for(lambda: probe.node.count_publishers('/sweep/events') >= 1, 30, '/sweep/events publisher')
    time.sleep(0.5)
    fut = client.send_goal_async(RunSweep.Goal(plan_yaml=text))
    wait_for(fut.done, 60, 'the goal to be accepted')
    assert fut.result().accepted
    return fut.result().get_result_async()


def test_sweep_on_measured_wind_and_the_fan_lease(tmp_path):
    table = tmp_path / 'fan.yaml'
    table.write_text('points: ' + str(TABLE) + '\n')
    with AbbDriveEmulator() as drive:
        tunnel = NodeProcess('flap_motor', 'tunnel_node', {
            'backend': 'abb', 'wind_source': 'pitot', 'abb.host': '127.0.0.1', 'abb.port': drive.port,
            'abb.calibration_file': str(table), 'abb.accel_time_s': 1.0, 'abb.decel_time_s': 1.0,
            'abb.step_s': 0.1, 'abb.start_timeout_s': 20.0, 'at_setpoint_band_mps': 0.1,
            'watchdog_timeout_s': 2.0})
        procs = [tunnel,
                 NodeProcess('flap_motor', 'motor_node', {'acceleration_hzps': 10.0, 'pitch_rate_degps': 30.0,
                                                          'pitch_settle_s': 0.1, 'watchdog_timeout_s': 1.0}),
                 NodeProcess('flap_daq', 'daq_node', {'sample_rate_hz': 1000.0, 'block_rate_hz': 20.0,
                                                      'tare_samples': 200})]
        for p in procs:
            p.start()
        probe = Probe('tunnel_sweep_probe', events_executor=False)
        rig = Rig(probe, drive)
        rig.lease = False                 # the sweep holds the lease here
        states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
        events = probe.collect(TrialEvent, '/sweep/events', qos.EVENTS)
        sweep = NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path / 'j'),
                                                         'startup_timeout_s': 60.0})
        try:
            wait_for(lambda: states and states[-1].fault == '', 60, 'a healthy tunnel')
            sweep.start()
            from rclpy.action import ActionClient
            client = ActionClient(probe.node, RunSweep, '/sweep/run')
            result = send_goal(client, probe, PLAN.format(name='abb', freqs='[0, 4.0]'))
            wait_for(result.done, 300, 'the sweep result')
            res = result.result().result
            assert res.success, res.message
            assert res.n_completed == 2
            starts = [stamp_to_ns(e.header.stamp) for e in events if e.event == TrialEvent.START]
            ends = [stamp_to_ns(e.header.stamp) for e in events if e.event == TrialEvent.END]
            assert len(starts) == 2 and len(ends) == 2
            inside = [s for s in states for a, b in zip(starts, ends) if a <= stamp_to_ns(s.header.stamp) <= b]
            assert inside and all(s.wind_speed_source == 'pitot' and s.fault == '' for s in inside)
            assert all(abs(s.wind_speed_mps - 4.0) <= 0.1 for s in inside), 'windows on measured wind'
            wait_for(lambda: drive.ref1 == 0 and drive.speed == 0.0, 60, 'wind off at the end')

            # a longer sweep; kill -9 the sweep node while the fan runs: the lease lapses
            result = send_goal(client, probe, PLAN.format(name='abb-long', freqs='[0, 4.0, 3.0, 2.0]'))
            wait_for(lambda: drive.speed > 200 and any(e.event == TrialEvent.START for e in events[len(starts) * 2:]),
                     120, 'the fan running in the second sweep')
            sweep.proc.send_signal(signal.SIGKILL)
            sweep.wait(30)
            wait_for(lambda: drive.ref1 == 0 and drive.history[-1] == 0x047E, 60,
                     'the fan lease ramps the fan down')
            wait_for(lambda: drive.speed == 0.0, 60, 'the fan at rest')
            assert 'watchdog' in tunnel.log()
            assert math.isfinite(states[-1].wind_speed_mps)
            client.destroy()
        finally:
            rig.close()
            sweep.stop(timeout=20)
            probe.close()
            for p in reversed(procs):
                p.stop(timeout=20)
