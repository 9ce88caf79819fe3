"""Stopping rules on the sim graph (issue 27): a plan whose `stop` rule is loose enough to be met
at once (se_cm 1.0, min_wingbeats 6, max_wingbeats 40) really ends its windows early.

The real nodes (tunnel, motor, daq, recorder, sweep and the live analysis_node) run two trials
of 40 planned wingbeats. Each window must end early: the bag's END says 'stopped: se_cm ...'
with its whole wingbeats, the journal's window facts carry the same end_reason, flap-analyze's
trials.csv (valid trials only) has them with n_wingbeats_used = the END's count < 40, and the live
/analysis/trial_result agrees with flap-analyze.
"""
import math
import textwrap

import pytest

pytest.importorskip('rclpy')

from faultrig import DEFAULT_NODES, FaultRig  # noqa: E402
from rosproc import wait_for  # noqa: E402

SWEEP_ID = 'stopsim'
N_PLANNED = 40
PLAN = textwrap.dedent(f"""
    name: {SWEEP_ID}
    body_configs: [half]
    wings: [true]
    wind_speeds_mps: [4.0]
    frequencies_hz: [4.0]
    angles_deg: [-4, 4]
    n_wingbeats: {N_PLANNED}
    order: [body_config, wings, angle, wind_speed, frequency]
    spin_down_between_trials: false
    wind_off_at_end: true
    stop: {{se_cm: 1.0, min_wingbeats: 6, max_wingbeats: {N_PLANNED}}}
    settle: {{wind_s: 0.3, pitch_s: 0.2, wingbeat_s: 0.3, tare_s: 0.3, resume_s: 1.0, rig_change_s: 0.1}}
    tare: {{when: once, post_trial: false}}
    suspenders: {{sensor_stale_s: 5.0, max_trips_per_trial: 5}}
    estimate: {{wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 30, wingbeat_ramp_hz_per_s: 10,
                tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}}
    """)


def bag_ends(bag):
    """(trial_id, end_reason, end_wingbeats) of every END in the bag."""
    from rosbags.rosbag2 import Reader
    from flap_bag.msgdefs import build_typestore
    out = []
    with Reader(bag) as reader:
        store, _ = build_typestore(reader.connections)
        conns = [c for c in reader.connections if c.topic == '/sweep/events']
        for conn, _, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            if msg.event == 1:
                out.append((msg.spec.trial_id, msg.end_reason, int(msg.end_wingbeats)))
    return out


def test_a_plan_with_a_stop_rule_ends_its_windows_early(tmp_path):
    from flap_common.ros import qos
    from flap_msgs.msg import TrialResult, WindowStop
    rig = FaultRig(tmp_path, nodes=DEFAULT_NODES + ('analysis',))
    with rig:
        results = rig.probe.collect(TrialResult, '/analysis/trial_result', qos.EVENTS)
        stops = rig.probe.collect(WindowStop, '/analysis/window_stop', qos.EVENTS)
        plan = tmp_path / f'{SWEEP_ID}.yaml'
        plan.write_text(PLAN)
        sweep = rig.flap_sweep(plan)
        code = rig.finish(sweep)
        assert code == 0, rig.output(sweep) + rig.logs()
        wait_for(lambda: len(results) >= 2, 60, 'two /analysis/trial_result')
        rig.at_rest()
        rig.stop_recorder()
        live = {m.spec.trial_id: m for m in results}
        n_stops = len(stops)

    ends = bag_ends(tmp_path / 'bag')
    assert len(ends) == 2 and n_stops == 2, (ends, n_stops)
    for _, reason, n in ends:
        assert reason.startswith('stopped: se_cm ') and reason.endswith(f'after {n} wingbeats'), reason
        assert 6 <= n < N_PLANNED

    records = rig.journal(SWEEP_ID)
    completed = {r['trial_id']: r['outcome']['window'] for r in records if r['event'] == 'trial_completed'}
    assert {t: (w['end_reason'], w['n_complete_wingbeats']) for t, w in completed.items()} == \
        {t: (reason, n) for t, reason, n in ends}

    rows = {r['trial_id']: r for r in rig.analyze()}
    assert set(rows) == set(completed)          # trials.csv holds the valid trials only
    for tid, reason, n in ends:
        row = rows[tid]
        assert int(row['n_wingbeats_used']) == n < N_PLANNED
        m = live[tid]
        assert m.valid and m.n_wingbeats_used == n
        assert math.isclose(m.cm_le, float(row['cm_le']), rel_tol=1e-6, abs_tol=1e-9), (m.cm_le, row['cm_le'])
