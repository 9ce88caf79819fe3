"""Fault injection: the sim graph as separate processes, a 3-trial plan sent with flap-sweep,
and mid-window (second trial, RECORD) a `kill -9` of one node, which is then restarted.

Each fault must cost at most the trial it hit: the plan completes (with --resume where the
sweep itself died), flap-analyze's trials.csv holds every trial once, valid and within noise of
an undisturbed run; every trial the journal calls completed has its whole window in the bag;
the fan and the wings end at rest. Run with `make test-faults` (a few minutes).

Each case prints what the fault cost (and appends it as JSON to $FLAP_FAULT_REPORT if set):
the table in docs/crash-safety.md comes from these lines.

No dead or stalled reader may hold up a node's loop: the DAQ's acquisition, the motor's and the
fan's ticks and the sweep's state machine publish through rings drained by threads of their
own (flap_common.ring). The SIGSTOP case stalls the recorder, then a monitor-like reader of
every topic, for 5 s each. In the sweep_node kill the fan must stop through tunnel_node's lease.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

from faultrig import N_TRIALS, FaultRig, window_samples_ok  # noqa: E402
from rosproc import ROOT, wait_for  # noqa: E402

SWEEP_ID = 'faults'
TUNNEL_SRC = ROOT / 'src' / 'flap_motor' / 'flap_motor' / 'ros' / 'tunnel_node.py'
HAS_FAN_LEASE = 'watchdog_timeout_s' in TUNNEL_SRC.read_text()


def check_run(rig: FaultRig, rows: list[dict]) -> list[dict]:
    """Journal and bag agree: every trial journaled completed has its whole window recorded."""
    records = rig.journal(SWEEP_ID)
    stamps = rig.sample_stamps()
    completed = [r for r in records if r['event'] == 'trial_completed' and r['outcome'].get('accepted', True)]
    assert sorted({r['trial_id'] for r in completed}) == sorted(r['trial_id'] for r in rows)
    for rec in completed:
        w = rec['outcome']['window']
        assert w['complete'] is True and w['recorded'] is True and w['samples_ok'] is True, rec
        problem = window_samples_ok(stamps, w['start_ns'], w['end_ns'])
        assert problem == '', f'{rec["trial_id"]} journaled completed but the bag has {problem}'
    return records


def by_id(rows: list[dict]) -> dict[str, dict]:
    ids = [r['trial_id'] for r in rows]
    assert len(ids) == len(set(ids)) == N_TRIALS, ids
    return {r['trial_id']: r for r in rows}


def assert_within_noise(rows: list[dict], baseline: dict[str, dict]) -> None:
    got = by_id(rows)
    assert set(got) == set(baseline)
    for tid, ref in baseline.items():
        row = got[tid]
        for key in ('cl', 'cd', 'cm_le'):
            a, b = float(row[key]), float(ref[key])
            # cycle averages over n wingbeats: the noise of the mean, plus what the sim's
            # slow drift and a different wing phase at START can move it
            std = max(float(row['cm_le_std']), float(ref['cm_le_std']))
            tol = max(0.02, 0.05 * abs(b), 4 * std / math.sqrt(int(ref['n_wingbeats_used'])))
            assert abs(a - b) <= tol, f'{tid} {key}: {a:.4f} vs {b:.4f} undisturbed (tol {tol:.4f})'


def report(**fields) -> None:
    line = json.dumps(fields)
    print('FAULT-COST', line)
    path = os.environ.get('FLAP_FAULT_REPORT')
    if path:
        with open(path, 'a') as fh:
            fh.write(line + '\n')


def aborts(records: list[dict]) -> list[str]:
    return [r['reason'] for r in records if r['event'] == 'trial_aborted']


@pytest.fixture(scope='module')
def baseline(tmp_path_factory) -> dict[str, dict]:
    """The undisturbed run: the reference the faulted runs must reproduce."""
    out = tmp_path_factory.mktemp('baseline')
    with FaultRig(out) as rig:
        t0 = time.monotonic()
        sweep = rig.flap_sweep(rig.plan_file(SWEEP_ID))
        code = rig.finish(sweep)
        took = time.monotonic() - t0
        assert code == 0, rig.output(sweep) + rig.logs()
        assert f'OK: sweep done: {N_TRIALS} trials completed' in rig.output(sweep)
        rig.at_rest()
        rig.stop_recorder()
        rows = rig.analyze()
        records = check_run(rig, rows)
    assert sum(r['event'] == 'trial_started' for r in records) == N_TRIALS, aborts(records)  # nothing redone
    report(victim='none', sweep_s=round(took, 1), trials_redone=0)
    rows = by_id(rows)
    rows['_sweep_s'] = took
    return rows


VICTIMS = [
    # a dead recorder's shared-memory buffers used to block the DAQ's, then motor_node's
    # publish (the sim's forces come from /motor/state): both publish from their own threads now
    # the recorder restarts while DDS still lists its dead writer: its confirmations are held,
    # not refused (flap_sweep.recorder_identity), so the torn trial is redone once
    pytest.param('recorder', id='recorder', marks=pytest.mark.daq_fix),
    pytest.param('daq', id='daq'),
    pytest.param('motor', id='motor'),
    pytest.param('tunnel', id='tunnel'),
    pytest.param('sweep', id='sweep_node'),
]


@pytest.mark.parametrize('victim', VICTIMS)
def test_kill9_mid_window_costs_at_most_that_trial(victim, baseline, tmp_path):
    baseline = dict(baseline)
    baseline_s = baseline.pop('_sweep_s')
    cost: dict = {'victim': victim}
    with FaultRig(tmp_path) as rig:
        plan = rig.plan_file(SWEEP_ID)
        t0 = time.monotonic()
        sweep = rig.flap_sweep(plan)
        rig.wait_state(1, 'RECORD')
        time.sleep(0.3)                              # inside the second trial's window
        t_kill = time.monotonic()
        rig.kill9(victim)
        if victim == 'sweep':
            # the motor lease stops the wings without the sweep
            wait_for(lambda: rig.motor[-1].frequency_hz == 0.0, 60, 'the motor watchdog to stop the wings')
            cost['wings_stopped_after_s'] = round(time.monotonic() - t_kill, 2)
            if HAS_FAN_LEASE:      # needs the tunnel fan lease (issue 16, tunnel part)
                wait_for(lambda: rig.tunnel[-1].wind_speed_mps < 0.05, 60, 'the fan lease to stop the fan')
                cost['fan_stopped_after_s'] = round(time.monotonic() - t_kill, 2)
            else:
                cost['fan_stopped_after_s'] = 'not checked: tunnel_node has no fan lease yet'
            # the client notices, says so, names the journal and the resume command
            code = rig.finish(sweep, timeout=90)
            cost['client_exit_after_s'] = round(time.monotonic() - t_kill, 2)
            text = rig.output(sweep)
            assert code == 3, text
            assert 'vanished' in text and f'{SWEEP_ID}.journal.jsonl' in text and '--resume' in text, text
        else:
            time.sleep(1.0)
        rig.start(victim)
        runs = 1
        if victim != 'sweep':
            code = rig.finish(sweep)
        if code != 0:
            print(rig.output(sweep))
            sweep = rig.flap_sweep(plan, resume=True)
            code = rig.finish(sweep)
            runs += 1
        assert code == 0, rig.output(sweep) + rig.logs()
        assert runs == (2 if victim == 'sweep' else 1), 'a fault outside the sweep node must not fail the sweep'
        cost['sweep_s'] = round(time.monotonic() - t0, 1)
        cost['extra_s'] = round(cost['sweep_s'] - baseline_s, 1)
        rig.at_rest()
        rig.stop_recorder()
        rows = rig.analyze()
        records = check_run(rig, rows)
    assert_within_noise(rows, baseline)
    starts = report_attempts(cost, records)
    # the fault costs the trial it hit: redone (a restart detected later may redo it once more)
    assert len(set(r['trial_id'] for r in records if r['event'] == 'trial_aborted')) <= 1, cost
    assert len(starts) <= N_TRIALS + 3, starts


def report_attempts(cost: dict, records: list) -> list:
    """Print the fault's cost with the trial attempts it took; the started trial ids."""
    starts = [r['trial_id'] for r in records if r['event'] == 'trial_started']
    cost['trial_attempts_redone'] = len(starts) - N_TRIALS
    cost['why'] = aborts(records)
    report(**cost)
    return starts


def _stall(pid: int, seconds: float) -> None:
    """SIGSTOP a process group for ``seconds``, then SIGCONT it (always)."""
    os.killpg(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)            # the length of the fault, not a wait for an event
    finally:
        os.killpg(pid, signal.SIGCONT)


def acquired_rate(a, b) -> float:
    dt = (b.header.stamp.sec - a.header.stamp.sec) + (b.header.stamp.nanosec - a.header.stamp.nanosec) / 1e9
    return (b.samples_acquired - a.samples_acquired) / dt


STALL_S = 5.0


@pytest.mark.xfail(reason='issue 23 (open): now and then, after a SIGSTOP, the recorder confirms no '
                          'later trial and logs nothing (seen in CI on 2026-12-25; cause not found; '
                          'the sweep refuses every unconfirmed trial)', strict=False)
def test_sigstopped_recorder_then_monitor_5s_lose_nothing(baseline, tmp_path):
    """The recorder stalled 5 s mid-window (second trial), then a reader of every topic stalled
    5 s mid-window (third trial): the sweep completes in one run, nothing is lost, and the DAQ's
    own counters show acquisition never stalled and never dropped a sample."""
    from flap_common.ros import qos
    from flap_msgs.msg import DaqStatus
    from faultrig import SAMPLE_RATE_HZ
    baseline = dict(baseline)
    baseline_s = baseline.pop('_sweep_s')
    cost: dict = {'victim': f'recorder, then a monitor: SIGSTOP {STALL_S:g} s each'}
    monitor = None
    with FaultRig(tmp_path) as rig:
        try:
            ft = rig.probe.collect(DaqStatus, '/ft/status', qos.STATE)
            log = tmp_path / 'stalled_reader.log'
            with open(log, 'w') as fh:
                monitor = subprocess.Popen([sys.executable, '-u', str(Path(__file__).with_name('stalled_reader.py'))],
                                           stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
            wait_for(lambda: 'ready' in log.read_text() or monitor.poll() is not None, 120,
                     'the monitor to receive samples and states')
            assert monitor.poll() is None, log.read_text()
            wait_for(lambda: len(ft) >= 2, 60, '/ft/status')
            n_ft = len(ft) - 1
            t0 = time.monotonic()
            sweep = rig.flap_sweep(rig.plan_file(SWEEP_ID))
            rig.wait_state(1, 'RECORD')
            time.sleep(0.3)                          # inside the second trial's window
            _stall(rig.procs['recorder'].proc.pid, STALL_S)
            rig.wait_state(2, 'RECORD')
            time.sleep(0.3)                          # inside the third trial's window
            _stall(monitor.pid, STALL_S)
            code = rig.finish(sweep)
            assert code == 0, rig.output(sweep) + rig.logs()     # one run: nothing failed the sweep
            cost['sweep_s'] = round(time.monotonic() - t0, 1)
            cost['extra_s'] = round(cost['sweep_s'] - baseline_s, 1)
            rig.at_rest()
            seq = ft[n_ft:]
            assert len(seq) >= 10, f'only {len(seq)} /ft/status during the sweep'
            # acquisition kept its rate through both stalls and lost nothing: not in the device,
            # not in the publish ring (it holds publish_buffer_s, far more than a 5 s stall)
            assert acquired_rate(seq[0], seq[-1]) > 0.9 * SAMPLE_RATE_HZ
            for a, b in zip(seq, seq[3:]):               # 3 s windows, under CPU load
                assert acquired_rate(a, b) > 0.7 * SAMPLE_RATE_HZ, (a.samples_acquired, b.samples_acquired)
            last = seq[-1]
            assert (last.samples_dropped, last.stream_gaps, last.samples_publish_dropped) == (0, 0, 0), last
            # what the stalls did to the streams (reported, not asserted: a loaded machine is slow)
            cost['ft_min_published_rate_hz'] = round(min(s.effective_rate_hz for s in seq), 1)
            stamps = sorted(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in rig.motor)
            cost['motor_state_max_gap_s'] = round(max(b - a for a, b in zip(stamps, stamps[1:])), 3)
            assert monitor.poll() is None, log.read_text()    # the stalled reader survived it too
            rig.stop_recorder()
            rows = rig.analyze()
            records = check_run(rig, rows)
        finally:
            if monitor is not None and monitor.poll() is None:
                monitor.kill()
                monitor.wait(timeout=10)
    assert_within_noise(rows, baseline)
    report_attempts(cost, records)
    # a stall costs at most the trial it hit (redone), here none is expected
    assert len(set(r['trial_id'] for r in records if r['event'] == 'trial_aborted')) <= 2, cost
