"""A sweep with motor_node backend:=galil pitch_backend:=akd and the lab's parameter file
(config/lab_rig.yaml), against the DMC and AKD emulators, beside the sim tunnel and DAQ, over
DDS: every trial completes, the windows hold the wingbeats counted from the stepper's TD, and
the pitch arm went to the plan's angles through the AKD's motion tasks."""
import math
import textwrap
import time

import pytest

from akd_emulator import AkdEmulator
from galil_emulator import GalilEmulator
from rosproc import ROOT, NodeProcess, Probe, wait_for

from flap_common.ros import qos
from flap_common.timeutil import stamp_to_ns
from flap_msgs.msg import TrialEvent, WingState, Wingbeat
from geometry_msgs.msg import WrenchStamped

CPD = 16 * 29850.74
OFFSET = 52238083

PLAN = textwrap.dedent("""
    name: labrig
    body_configs: [half]
    wings: [true]
    wind_speeds_mps: [4.0]
    frequencies_hz: [0, 2.0]
    angles_deg: [-2, 3]
    n_wingbeats: 3
    gliding_window_s: 0.5
    settle: {wind_s: 0.1, pitch_s: 0.1, wingbeat_s: 0.2, tare_s: 0.1, resume_s: 0.5, rig_change_s: 0.1}
    tare: {when: new_angle, post_trial: false}
    estimate: {wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 10, wingbeat_ramp_hz_per_s: 3,
               tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}
    """)


def test_a_sweep_runs_on_the_lab_backends_against_the_emulators(tmp_path):
    from flap_sweep.ros.sweep_client import run_sweep
    galil = GalilEmulator()
    akd = AkdEmulator(position_counts=-OFFSET)
    args = ['--ros-args', '--params-file', str(ROOT / 'config' / 'lab_rig.yaml'),
            '-p', 'galil.host:=127.0.0.1', '-p', f'galil.port:={galil.port}',
            '-p', 'akd.host:=127.0.0.1', '-p', f'akd.port:={akd.port}',
            '-p', 'pitch_settle_s:=0.2']
    procs = [NodeProcess('flap_motor', 'tunnel_node', {'sim.tau_s': 0.2}),
             NodeProcess('flap_motor', 'motor_node', extra_args=args),
             NodeProcess('flap_daq', 'daq_node', {'sample_rate_hz': 1000.0, 'block_rate_hz': 20.0,
                                                  'tare_samples': 200})]
    plan = tmp_path / 'labrig.yaml'
    plan.write_text(PLAN)
    try:
        for p in procs:
            p.start()
        with Probe('lab_sweep_probe', events_executor=False) as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            beats = probe.collect(Wingbeat, '/motor/wingbeat', qos.EVENTS)
            events = probe.collect(TrialEvent, '/sweep/events', qos.EVENTS)
            tares = probe.collect(WrenchStamped, '/ft/tare_offsets', qos.LATCHED)
            wait_for(lambda: len(states) > 5, 60, '/motor/state (galil + akd)')
            with NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path),
                                                          'startup_timeout_s': 60.0}) as sweep:
                wait_for(lambda: probe.node.count_publishers('/sweep/events') >= 1, 60,
                         'the /sweep/events publisher')
                time.sleep(0.5)
                sweep_t0 = time.time_ns()
                result = run_sweep(plan_path=str(plan), timeout_s=400)
                assert result.success, result.message + '\n' + sweep.log()[-3000:]
                assert (result.n_trials, result.n_completed, result.n_failed) == (4, 4, 0)
            ours = [e for e in events if e.sweep_id == 'labrig']
            assert [e.event for e in ours] == [TrialEvent.START, TrialEvent.END] * 4
            stamps = sorted(stamp_to_ns(b.header.stamp) for b in beats)
            for start, end in zip(ours[::2], ours[1::2]):
                s, e = stamp_to_ns(start.header.stamp), stamp_to_ns(end.header.stamp)
                if start.spec.frequency_hz > 0:
                    inside = [b for b in stamps if s < b <= e]
                    assert len(inside) >= start.spec.n_wingbeats + 1
                    periods = [(b - a) / 1e9 for a, b in zip(inside, inside[1:])]
                    assert all(p == pytest.approx(0.5, rel=0.03) for p in periods)
            moves = akd.written('MT.P')                     # relative moves: 0 -> -2 -> 3 deg
            assert len(moves) == 2
            assert moves[0] == pytest.approx(-2 * CPD, abs=2) and moves[1] == pytest.approx(5 * CPD, abs=2)
            assert math.degrees(states[-1].pitch_rad) == pytest.approx(3.0, abs=0.05)
            # the lab's practice: the drive disabled before every tare and trial, enabled before
            # every move (the emulator refuses MT.MOVE on a disabled drive: no refusals)
            assert akd.written('DRV.DIS') and len(akd.written('DRV.EN')) >= 3
            for e in ours:
                if e.event == TrialEvent.START:
                    assert not akd.enabled_at(stamp_to_ns(e.header.stamp) / 1e9), \
                        'the AKD was enabled when a trial started'
            # the sweep's tares; not the DAQ's latched zero offsets from its start, which may
            # come after the motor node enabled the drive at connect
            tares = [t for t in tares if stamp_to_ns(t.header.stamp) >= sweep_t0]
            assert tares, 'tares were taken'
            for t in tares:
                assert not akd.enabled_at(stamp_to_ns(t.header.stamp) / 1e9), \
                    'the AKD was enabled during a tare'
            # the lab's hardware trigger: output 1 high for each of the four windows
            levels = [lvl for _t, n, lvl in galil.output_log if n == 1]
            assert levels.count(1) == 4 and levels[-1] == 0, levels
            assert galil.refused() == [] and akd.refusals == []
            assert galil.axis('B').tp() == 0, 'the stepper has no encoder: TD counted the beats'
    finally:
        for p in reversed(procs):
            p.stop(timeout=30)
        galil.close()
        akd.close()


def test_a_pitch_arm_fault_mid_trial_suspends_the_sweep(tmp_path):
    """The AKD is disabled during the trial; the arm sinking (a drive fault, a slipping brake)
    is seen by the supervision, the motor latches FAULT and the sweep suspends, naming it."""
    import threading

    from flap_msgs.msg import SweepStatus
    from flap_sweep.ros.sweep_client import run_sweep
    galil = GalilEmulator()
    akd = AkdEmulator(position_counts=-OFFSET)
    args = ['--ros-args', '--params-file', str(ROOT / 'config' / 'lab_rig.yaml'),
            '-p', 'galil.host:=127.0.0.1', '-p', f'galil.port:={galil.port}',
            '-p', 'akd.host:=127.0.0.1', '-p', f'akd.port:={akd.port}',
            '-p', 'pitch_settle_s:=0.2']
    procs = [NodeProcess('flap_motor', 'tunnel_node', {'sim.tau_s': 0.2}),
             NodeProcess('flap_motor', 'motor_node', extra_args=args),
             NodeProcess('flap_daq', 'daq_node', {'sample_rate_hz': 1000.0, 'block_rate_hz': 20.0,
                                                  'tare_samples': 200})]
    plan = tmp_path / 'labrig.yaml'
    plan.write_text(PLAN.replace('n_wingbeats: 3', 'n_wingbeats: 40')
                    .replace('gliding_window_s: 0.5', 'gliding_window_s: 20.0'))
    outcome = {}
    try:
        for p in procs:
            p.start()
        with Probe('akd_fault_probe', events_executor=False) as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            events = probe.collect(TrialEvent, '/sweep/events', qos.EVENTS)
            status = probe.collect(SweepStatus, '/sweep/status', qos.LATCHED)
            wait_for(lambda: len(states) > 5, 60, '/motor/state (galil + akd)')
            with NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path),
                                                          'startup_timeout_s': 60.0}):
                wait_for(lambda: probe.node.count_publishers('/sweep/events') >= 1, 60,
                         'the /sweep/events publisher')

                def go():
                    try:
                        outcome['result'] = run_sweep(plan_path=str(plan), timeout_s=400,
                                                      on_feedback=None)
                    except Exception as exc:     # the sweep node is stopped below
                        outcome['error'] = exc
                runner = threading.Thread(target=go, daemon=True)
                runner.start()
                wait_for(lambda: any(e.event == TrialEvent.START for e in events), 120,
                         'the first trial running')
                assert not akd.enabled, 'the drive is disabled while the trial runs'
                akd.inject_fault(droop_counts_per_s=0.5 * CPD)     # the arm sinks 0.5 deg/s
                wait_for(lambda: status and 'pitch arm' in status[-1].suspend_reason, 60,
                         'the sweep suspended on the pitch arm')
                assert 'drifted' in status[-1].suspend_reason
                assert states[-1].mode == WingState.FAULT
                assert not [e for e in events if e.event == TrialEvent.END], \
                    'the faulted trial did not complete'
                assert 'result' not in outcome, 'the sweep holds, it did not finish'
            runner.join(timeout=60)
    finally:
        for p in reversed(procs):
            p.stop(timeout=30)
        galil.close()
        akd.close()
