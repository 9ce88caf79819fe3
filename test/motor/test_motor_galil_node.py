"""motor_node backend:=galil pitch_backend:=akd with the lab's parameter file, against the DMC
and AKD emulators on 127.0.0.1, over DDS: a run, the faults, and the start-up refusals."""
import math

import pytest

from akd_emulator import AkdEmulator
from galil_emulator import GalilEmulator
from rosproc import ROOT, NodeProcess, Probe, wait_for

from diagnostic_msgs.msg import DiagnosticArray
from flap_common.ros import qos
from flap_common.timeutil import stamp_to_ns
from flap_msgs.msg import TrialEvent, WingState, Wingbeat
from flap_msgs.srv import SetPitch, SetWingbeat
from std_srvs.srv import Trigger

LAB = str(ROOT / 'config' / 'lab_rig.yaml')
CPD = 16 * 29850.74
OFFSET = 52238083


def lab_node(galil_port: int, akd_port: int, *more: str) -> NodeProcess:
    """motor_node with config/lab_rig.yaml, pointed at the emulators."""
    args = ['--ros-args', '--params-file', LAB, '-p', 'galil.host:=127.0.0.1',
            '-p', f'galil.port:={galil_port}', '-p', 'akd.host:=127.0.0.1',
            '-p', f'akd.port:={akd_port}', '-p', 'watchdog_timeout_s:=0.0']
    for m in more:
        args += ['-p', m]
    return NodeProcess('flap_motor', 'motor_node', extra_args=args)


def test_lab_rig_run_and_faults_against_the_emulators():
    galil = GalilEmulator()
    akd = AkdEmulator(position_counts=-OFFSET)          # the arm at 0 deg
    try:
        with lab_node(galil.port, akd.port, 'galil.estop_input:=5') as node, \
                Probe('lab_probe') as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            beats = probe.collect(Wingbeat, '/motor/wingbeat', qos.EVENTS)
            diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
            wait_for(lambda: states, 60, '/motor/state from motor_node (galil + akd)')
            for cmd in ('MTB=-2', 'AGB=2', 'AUB=9', 'LCB=1', 'KSB=16', 'YBB=200', 'SHB'):
                assert cmd in galil.sent(), f'{cmd} sent at connect (the lab set-up)'
            assert akd.written('DRV.EN') == [1]
            call = lambda srv, name, req: probe.call(srv, name, req)  # noqa: E731

            # pitch: the measured angle from the AKD position register, not the setpoint
            resp = call(SetPitch, '/motor/set_pitch', SetPitch.Request(pitch_rad=math.radians(6)))
            assert resp.success, resp.message
            wait_for(lambda: akd.written('MT.P') == [round(6 * CPD)], 10, 'the AKD move')
            wait_for(lambda: abs(math.degrees(states[-1].pitch_rad) - 6) < 0.05, 60,
                     'the AKD arm at 6 deg')
            assert any(0.01 < math.degrees(s.pitch_rad) < 5.9 for s in states), \
                'pitch_rad followed the ramp (a measurement), it did not jump to the setpoint'

            # wingbeat: 2 Hz from the step counts, at the lab's quantised ramp
            resp = call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=2.0))
            assert resp.success, resp.message
            assert galil.sent('ACB=')[-1] == f'ACB={3 * 51200}'
            assert galil.sent('SPB=')[-1] == 'SPB=102400' and not galil.sent('JG'), \
                'a finite move (PR renewed by IP), never an unbounded jog'
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 60, 'RUNNING at 2 Hz')
            assert states[-1].frequency_hz == pytest.approx(2.0, rel=0.01)
            assert states[-1].at_setpoint
            n0 = len(beats)
            wait_for(lambda: len(beats) >= n0 + 5, 60, 'wingbeats from TD')
            stamps = [stamp_to_ns(b.header.stamp) for b in beats[n0:]]
            assert (stamps[-1] - stamps[0]) / (len(stamps) - 1) / 1e9 == pytest.approx(0.5, rel=0.02)
            assert galil.axis('B').tp() == 0, 'no encoder: TP never moved, TD did'

            # a limit switch: FAULT with its meaning; reset waits for the switch
            galil.trip_limit('B', forward=True)
            wait_for(lambda: states[-1].mode == WingState.FAULT, 60, 'FAULT on the limit')
            assert 'forward limit switch active' in states[-1].fault
            wait_for(lambda: states[-1].frequency_hz == 0, 60, 'the wings stopped')
            resp = call(Trigger, '/motor/reset', Trigger.Request())
            assert not resp.success and 'limit switch' in resp.message
            galil.trip_limit('B', forward=True, active=False)
            wait_for(lambda: call(Trigger, '/motor/reset', Trigger.Request()).success, 60,
                     'reset once the switch is released')
            wait_for(lambda: states[-1].mode == WingState.IDLE, 60, 'IDLE after reset')

            # a lost connection: FAULT at once, reconnect, ST, then reset; no node restart
            assert call(SetWingbeat, '/motor/set_wingbeat',
                        SetWingbeat.Request(frequency_hz=1.0)).success
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 60, 'RUNNING at 1 Hz')
            galil.offline = True
            galil.drop_clients()
            wait_for(lambda: states[-1].mode == WingState.FAULT, 60, 'FAULT on the lost link')
            assert 'connection lost' in states[-1].fault
            assert not call(Trigger, '/motor/reset', Trigger.Request()).success
            n_st = galil.sent().count('ST')
            galil.offline = False
            wait_for(lambda: galil.sent().count('ST') > n_st, 60, 'ST after the reconnect')
            wait_for(lambda: call(Trigger, '/motor/reset', Trigger.Request()).success, 60,
                     'reset after the reconnect')
            assert not galil.axis('B').profiling, 'the axis was stopped before the reset'
            assert node.alive()

            # the pitch arm's limit switch: FAULT too
            akd.set_limit(1)
            # (a WingState from before the reset may still be the newest one: wait for the reason)
            wait_for(lambda: states[-1].mode == WingState.FAULT
                     and 'AKD limit switch active' in states[-1].fault, 60, 'FAULT on the AKD limit')
            akd.set_limit(0)
            wait_for(lambda: call(Trigger, '/motor/reset', Trigger.Request()).success, 60,
                     'reset once the AKD limit is clear')

            # the hardware e-stop input: ESTOP, stopped, energised; reset once released
            assert call(SetWingbeat, '/motor/set_wingbeat',
                        SetWingbeat.Request(frequency_hz=2.0)).success
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 60, 'RUNNING before the e-stop')
            galil.set_input(5, 0)
            wait_for(lambda: states[-1].mode == WingState.ESTOP, 60, 'ESTOP from input 5')
            assert 'e-stop input' in states[-1].fault
            wait_for(lambda: not galil.axis('B').profiling and states[-1].frequency_hz == 0.0, 60,
                     'the wings stopped')
            assert galil.axis('B').servo and not galil.turn_by_hand('B', 1000), \
                'the e-stop keeps the stepper energised (no MO: the linkage would turn by hand)'
            assert not call(Trigger, '/motor/reset', Trigger.Request()).success
            galil.set_input(5, 1)
            wait_for(lambda: call(Trigger, '/motor/reset', Trigger.Request()).success, 60,
                     'reset once the e-stop is released')

            # a stop parks the wings at midstroke; nothing sent was refused
            assert call(SetWingbeat, '/motor/set_wingbeat',
                        SetWingbeat.Request(frequency_hz=1.0)).success
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 60, 'RUNNING again')
            assert call(Trigger, '/motor/stop', Trigger.Request()).success
            wait_for(lambda: states[-1].mode == WingState.IDLE, 60, 'IDLE (parked)')
            assert abs(states[-1].theta_rad) < 0.01, 'wings parked at midstroke'
            assert galil.refused() == [] and akd.refusals == []
            assert diags and all('SIMULATED PITCH ARM' not in d.status[0].message for d in diags)
            values = {kv.key: kv.value for d in diags for st in d.status if st.name.endswith('wingbeat motor')
                      for kv in st.values}
            assert values.get('phase_source', '').startswith('open-loop stepper: no encoder'), values
    finally:
        galil.close()
        akd.close()


def test_hardware_wingbeat_needs_an_explicit_pitch_backend():
    galil = GalilEmulator()
    try:
        for extra, expect in (((), 'needs pitch_backend'),
                              (('pitch_backend:=sim',), 'allow_sim_pitch:=true')):
            args = ['--ros-args', '-p', 'backend:=galil', '-p', 'galil.host:=127.0.0.1',
                    '-p', f'galil.port:={galil.port}']
            for e in extra:
                args += ['-p', e]
            node = NodeProcess('flap_motor', 'motor_node', extra_args=args)
            node.start()
            assert node.wait(60) == 2, node.log()
            assert expect in node.log()
            node.stop()
    finally:
        galil.close()


def test_allowed_sim_pitch_beside_the_galil_says_so_everywhere():
    galil = GalilEmulator()
    try:
        params = {'backend': 'galil', 'pitch_backend': 'sim', 'allow_sim_pitch': True,
                  'galil.host': '127.0.0.1', 'galil.port': galil.port, 'watchdog_timeout_s': 0.0}
        with NodeProcess('flap_motor', 'motor_node', params) as node, Probe('simpitch') as probe:
            diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
            # the motor's own status (the node also reports its lease and its inputs apart)
            motor = lambda: [d for d in diags if 'wingbeat motor' in d.status[0].name]  # noqa: E731
            wait_for(lambda: len(motor()) >= 2, 60, 'diagnostics')
            assert all('SIMULATED PITCH ARM' in d.status[0].message for d in motor())
            resp = probe.call(SetPitch, '/motor/set_pitch', SetPitch.Request(pitch_rad=0.05))
            assert resp.success and 'SIMULATED PITCH ARM' in resp.message
            assert 'SIMULATED PITCH ARM' in node.log()
    finally:
        galil.close()


def test_unreachable_galil_is_a_clear_start_error():
    emu = GalilEmulator()
    port = emu.port
    emu.close()
    node = NodeProcess('flap_motor', 'motor_node', {'backend': 'galil', 'pitch_backend': 'manual',
                                                    'galil.host': '127.0.0.1', 'galil.port': port})
    node.start()
    assert node.wait(60) == 2
    assert 'cannot start the Galil backend' in node.log() and 'galil.host' in node.log()
    node.stop()


def test_kill_9_while_flapping_the_axis_stops_by_itself_within_the_bound():
    """No lease inside motor_node can help here: the controller's own finite move must."""
    import signal
    galil = GalilEmulator()
    akd = AkdEmulator(position_counts=-OFFSET)
    lease, f, a = 1.5, 5.0, 3.0
    bound = lease + f / (2 * (int(a * 51200) // 1024 * 1024 / 51200))
    try:
        with lab_node(galil.port, akd.port, f'galil.motion_lease_s:={lease}') as node, \
                Probe('kill_probe') as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            wait_for(lambda: states, 60, '/motor/state')
            assert f'within {bound:.2f} s' in node.log(), 'the bound is stated at start'
            resp = probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=f))
            assert resp.success, resp.message
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 60, 'RUNNING at 5 Hz')
            assert not galil.sent('JG'), 'no unbounded jog'
            t_kill = galil.time()
            node.send_signal(signal.SIGKILL)
            node.wait(30)
            wait_for(lambda: not galil.axis('B').profiling, 30, 'the axis at rest')
            ax = galil.axis('B')
            assert ax.stopped_at - t_kill <= bound, (ax.stopped_at - t_kill, bound)
            assert ax.sc == 1, 'it ran out its move (no ST from anyone)'
    finally:
        galil.close()
        akd.close()


def test_an_unreachable_akd_does_not_slow_the_wingbeat_loop():
    """The AKD's Modbus I/O has its own thread: a drive that never answers (io_timeout_s per
    request) leaves /motor/state at its rate and the wingbeat axis renewed."""
    galil = GalilEmulator()
    akd = AkdEmulator(position_counts=-OFFSET)
    try:
        with lab_node(galil.port, akd.port, 'akd.io_timeout_s:=1.0'), \
                Probe('akd_hang_probe') as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            wait_for(lambda: len(states) > 10, 60, '/motor/state')
            assert probe.call(SetWingbeat, '/motor/set_wingbeat',
                              SetWingbeat.Request(frequency_hz=2.0)).success
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 60, 'RUNNING')
            n0 = len(states)
            wait_for(lambda: len(states) > n0 + 400, 60, '400 states before the hang')
            b = [stamp_to_ns(s.header.stamp) for s in states[n0:]]
            baseline = (len(b) - 1) / ((b[-1] - b[0]) / 1e9)
            akd.hang(True)
            resp = probe.call(SetPitch, '/motor/set_pitch', SetPitch.Request(pitch_rad=0.05))
            assert resp.success, 'a pitch command returns at once: the I/O thread sends it'
            n0 = len(states)
            wait_for(lambda: len(states) > n0 + 400, 60, '400 more states')
            stamps = [stamp_to_ns(s.header.stamp) for s in states[n0:]]
            span = (stamps[-1] - stamps[0]) / 1e9
            rate = (len(stamps) - 1) / span
            assert rate >= 100.0, (f'/motor/state at {rate:.1f} Hz while the AKD hangs (before the '
                                   f'hang {baseline:.1f} Hz: below 100 too means an overloaded host)')
            assert states[-1].mode in (WingState.RUNNING, WingState.FAULT)
            assert not [f for f in (s.fault for s in states[n0:]) if 'motion lease' in f], \
                'the wingbeat move was renewed throughout'
            akd.hang(False)
    finally:
        akd.hang(False)
        galil.close()
        akd.close()


def test_trigger_output_marks_the_averaging_window():
    """galil.trigger_output (the lab's output 1): SB at the window's START, CB at its END."""
    galil = GalilEmulator()
    akd = AkdEmulator(position_counts=-OFFSET)
    try:
        with lab_node(galil.port, akd.port) as node, Probe('trigger_probe') as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            wait_for(lambda: states, 60, '/motor/state')
            assert galil.outputs.get(1) == 0, 'cleared at connect'
            pub = probe.node.create_publisher(TrialEvent, '/sweep/events', qos.EVENTS)
            wait_for(lambda: probe.node.count_subscribers('/sweep/events') >= 1, 30,
                     'motor_node subscribed to /sweep/events')
            pub.publish(TrialEvent(event=TrialEvent.START, sweep_id='t'))
            wait_for(lambda: galil.outputs.get(1) == 1, 30, 'SB 1 at START')
            pub.publish(TrialEvent(event=TrialEvent.END, sweep_id='t'))
            wait_for(lambda: galil.outputs.get(1) == 0, 30, 'CB 1 at END')
            assert [lvl for _t, n, lvl in galil.output_log if n == 1] == [0, 1, 0]
            assert node.alive()
    finally:
        galil.close()
        akd.close()
