"""A contract bag replayed over DDS into a real analysis_node gives the offline numbers exactly."""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rosproc import NodeProcess, Probe, wait_for

from flap_analysis.bagreader import ContractReader
from flap_analysis.cli import analyze
from flap_analysis.reduction import reduce_trial
from support.synthetic import SetTruth, campaign_trials, with_changes, write_campaign
from flap_common import topics
from flap_common.rig import Rig

HERE = Path(__file__).resolve().parent
RIG = Rig(le_offset_m=0.05)      # not the default: the node must take the bag's /rig/description
ANGLES = np.radians([-8.0, 0.0, 8.0])
BAD = 'half-U4-f4-a+0.0-wings'   # its wingbeats stop after 3 of 6
SE_TARGET_PER_DEG = 3e-4         # the gliding set (SE ~1.6e-4/deg) meets it, the 2-point set cannot


def same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    sets = {('half', 4.0, 0.0): SetTruth(-1.6, -0.02), ('half', 4.0, 4.0): SetTruth(-2.1, -0.03)}
    trials = campaign_trials(sets, ANGLES, body=SetTruth(0.3, 0.01), n_wingbeats=6, glide_s=1.0)
    trials = [with_changes(t, drop_wingbeats_after=3) if t.spec.trial_id == BAD else t for t in trials]
    path = tmp_path_factory.mktemp('replay') / 'campaign'
    write_campaign(path, trials, rig=RIG, rate_hz=500.0, noise=0.02, periodic=0.3, seed=4)
    return path, trials


def offline(path):
    """Per-trial reductions (as measured) and flap-analyze's own result on the same bag."""
    reader = ContractReader([path])
    rows = [reduce_trial(win) for _src, win in reader.windows()]
    assert not reader.issues, reader.issues
    return rows, analyze.run([str(path)], Path(str(path) + '-out'), figures=False,
                             se_target_per_rad=SE_TARGET_PER_DEG / (math.pi / 180))


@pytest.fixture(scope='module')
def live(bag):
    path, trials = bag
    from flap_msgs.msg import StabilitySlope, TrialResult
    with Probe('replay_probe') as probe:
        results = probe.collect(TrialResult, topics.ANALYSIS_TRIAL_RESULT)
        slopes = probe.collect(StabilitySlope, topics.ANALYSIS_STABILITY)
        params = {'prebuffer_s': 600.0, 'grace_s': 600.0, 'settle_s': 5.0, 'se_target_per_deg': SE_TARGET_PER_DEG}
        with NodeProcess('flap_analysis', 'analysis_node', params) as node:
            # results are reliable but volatile: the probe must be matched before the first one
            wait_for(lambda: all(probe.node.count_publishers(t) >= 1 for t in
                                 (topics.ANALYSIS_TRIAL_RESULT, topics.ANALYSIS_STABILITY)) or not node.alive(),
                     60, f'the analysis_node publishers\n{node.log()}')
            assert node.alive(), node.log()
            replay = subprocess.Popen([sys.executable, str(HERE / 'replay_bag.py'), str(path)],
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                      start_new_session=True)
            try:
                wait_for(lambda: len(results) >= len(trials) or replay.poll() is not None or not node.alive(), 120,
                         f'{len(trials)} TrialResults (got {len(results)})\n{node.log()}')
                time.sleep(1.0)     # the last stability messages follow the last result
            finally:
                if replay.poll() is None:
                    os.killpg(replay.pid, signal.SIGKILL)   # our replayer, by its own id
                out = replay.communicate(timeout=10)[0]
            assert 'replay done' in out, out
            # a monitor that joins now gets the whole table at once from the latched topic
            from flap_common.ros import qos
            from flap_msgs.msg import StabilityTable
            with Probe('late_probe') as late:
                tables = late.collect(StabilityTable, topics.ANALYSIS_STABILITY_TABLE, qos.LATCHED)
                wait_for(lambda: len(tables) >= 1, 60, f'a latched /analysis/stability_table\n{node.log()}')
            log = node.log()
        return list(results), list(slopes), log, tables[-1]


def test_trial_results_equal_the_offline_reduction_exactly(bag, live):
    path, trials = bag
    results, _slopes, log, _ = live
    rows, _ = offline(path)
    assert len(results) == len(trials) == len(rows), log
    by_id = {r.spec.trial_id: r for r in results}
    assert len(by_id) == len(results)          # one TrialResult per trial
    differ = [(row.trial_id, name, getattr(by_id[row.trial_id], name), getattr(row, name)) for row in rows
              for name in ('strouhal', 'cl', 'cd', 'cm_le', 'cl_std', 'cd_std', 'cm_le_std')
              if not same(getattr(by_id[row.trial_id], name), getattr(row, name))]
    assert not differ, (differ, log)
    for row in rows:
        msg = by_id[row.trial_id]
        assert msg.n_wingbeats_used == row.n_wingbeats_used
        assert (msg.valid, msg.message, msg.body_subtracted) == (row.valid, row.message, False)
        assert msg.sweep_id == row.sweep_id and msg.spec.pitch_rad == row.pitch_rad
        assert msg.spec.wings_attached == row.wings_attached and msg.spec.body_config == row.body_config


def test_trial_results_give_flap_analyzes_trials_csv_rows(bag, live):
    """flap-analyze's rows: body-only and invalid as measured, wings-on minus the replicate."""
    path, _ = bag
    results, _slopes, _log, _ = live
    _, result = offline(path)
    by_id = {r.spec.trial_id: r for r in results}
    subtracted = 0
    for row in result['rows']:
        msg = by_id[row.trial_id]
        if not row.body_subtracted:
            assert all(same(getattr(msg, k), getattr(row, k)) for k in ('cl', 'cd', 'cm_le', 'cm_le_std'))
            continue
        body = by_id[row.trial_id.replace('-wings', '-body')]
        for k in ('cl', 'cd', 'cm_le'):
            assert getattr(row, k) == getattr(msg, k) - getattr(body, k), k
        assert same(row.cm_le_std, math.sqrt(msg.cm_le_std ** 2 + body.cm_le_std ** 2))
        subtracted += 1
    assert subtracted == 5       # 6 wings-on trials, one invalid


def test_missing_wingbeats_reported_invalid_not_averaged(live):
    results, _, _, _ = live
    bad = [r for r in results if r.spec.trial_id == BAD]
    assert len(bad) == 1
    assert not bad[0].valid and 'wingbeats' in bad[0].message and math.isnan(bad[0].cm_le)
    good = [r for r in results if r.spec.trial_id != BAD]
    assert all(r.valid for r in good) and all(math.isfinite(r.cm_le) for r in good)


def test_stability_slopes_equal_the_offline_fit(bag, live):
    path, _ = bag
    _results, slopes, log, table = live
    _, result = offline(path)
    fits = [s for s in result['slopes'] if s.body_subtracted]   # offline also fits every set raw
    last = {}
    for m in slopes:
        last[(m.body_config, m.wind_speed_mps, m.frequency_hz)] = m
    assert set(last) == {(f.body_config, f.wind_speed_mps, f.frequency_hz) for f in fits}, log
    late = {(m.body_config, m.wind_speed_mps, m.frequency_hz): m for m in table.slopes}
    assert late.keys() == last.keys() and len(table.slopes) == len(fits)
    seen: dict = {}                                           # changed sets only: never the same twice
    for m in slopes:
        key, body = (m.body_config, m.wind_speed_mps, m.frequency_hz), repr([getattr(m, k) for k in (
            'n_angles', 'slope_per_rad', 'slope_se_per_rad', 'qsbe_full_per_rad', 'body_subtracted', 'se_target_met')])
        assert seen.get(key) != body, f'{key} re-sent unchanged'
        seen[key] = body
    for f in fits:
        m = last[(f.body_config, f.wind_speed_mps, f.frequency_hz)]
        t = late[(f.body_config, f.wind_speed_mps, f.frequency_hz)]
        assert t.header.stamp == m.header.stamp               # the set's change stamp, both ways
        assert all(same(getattr(t, k), getattr(m, k)) for k in ('slope_per_rad', 'slope_se_per_rad',
                                                                 'qsbe_full_per_rad', 'deviation_se'))
        for name in ('strouhal', 'slope_per_rad', 'slope_se_per_rad', 'intercept', 'qsbe_full_per_rad',
                     'qsbe_reduced_per_rad', 'x_ac_chord', 'deviation_se'):
            assert same(getattr(m, name), getattr(f, name)), (name, getattr(m, name), getattr(f, name))
        assert m.n_angles == f.n_angles and m.se_target_met == f.se_target_met
        assert m.body_subtracted == f.body_subtracted
    flapping = [f for f in fits if f.frequency_hz > 0]
    assert flapping and all(f.body_subtracted for f in fits)
    assert flapping[0].n_angles == 2       # the invalid trial is not in the set
    assert all(math.isfinite(f.qsbe_full_per_rad) for f in flapping)
    gliding = [last[(f.body_config, f.wind_speed_mps, f.frequency_hz)] for f in fits if f.frequency_hz == 0]
    assert [g.se_target_met for g in gliding] == [True]                  # early-stop advice
    assert [last[(f.body_config, f.wind_speed_mps, f.frequency_hz)].se_target_met for f in flapping] == [False]
