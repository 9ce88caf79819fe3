"""Fault injection: the sim graph as separate processes, a 3-trial plan sent with flap-sweep,
and mid-window (second trial, RECORD) a `kill -9` of one node, which is then restarted.

Each fault must cost at most the trial it hit: the plan completes (with --resume where the
sweep itself died), flap-analyze's trials.csv holds every trial once, valid and within noise of
an undisturbed run; every trial the journal calls completed has its whole window in the bag;
the fan and the wings end at rest. Run with `make test-faults` (a few minutes).

Each case prints what the fault cost (and appends it as JSON to $FLAP_FAULT_REPORT if set):
the README's "Crash safety" table comes from these lines.

The recorder kill is marked xfail (not strict): the DAQ can no longer be stalled by a dead
reader, but motor_node's /motor/state publisher still can, and the sim computes forces from
those states. In the sweep_node kill the fan must stop through tunnel_node's lease.
"""
from __future__ import annotations

import json
import math
import os
import time

import pytest

pytest.importorskip('rclpy')

from faultrig import N_TRIALS, WATCHDOG_S, FaultRig, window_samples_ok  # noqa: E402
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
    assert sum(r['event'] == 'trial_started' for r in records) == N_TRIALS   # nothing redone
    report(victim='none', sweep_s=round(took, 1), trials_redone=0)
    rows = by_id(rows)
    rows['_sweep_s'] = took
    return rows


VICTIMS = [
    # the DAQ no longer stalls on a dead reader (it passes here since that fix), but motor_node
    # still publishes /motor/state from its timer: a dead recorder can slow it, and the sim's
    # forces, computed from late states, can then be off in a redone trial (seen 2 in 5 runs
    # before the DAQ fix). Kept non-strict until motor_node publishes off its control thread.
    pytest.param('recorder', id='recorder', marks=[pytest.mark.daq_fix, pytest.mark.xfail(
        strict=False, reason='motor_node /motor/state can still be slowed by a dead reader')]),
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
    starts = [r['trial_id'] for r in records if r['event'] == 'trial_started']
    cost['trial_attempts_redone'] = len(starts) - N_TRIALS
    cost['why'] = aborts(records)
    report(**cost)
    # the fault costs the trial it hit: redone (a restart detected later may redo it once more)
    assert len(set(r['trial_id'] for r in records if r['event'] == 'trial_aborted')) <= 1, cost
    assert len(starts) <= N_TRIALS + 3, starts
