"""plans/paper-fast.yaml (issue 27): tare.when model, stopping rules, and what they cost."""
import math
from pathlib import Path

import pytest

from flap_sweep import steps as st
from flap_sweep.plan import PlanError, load_plan, parse_plan
from flap_sweep.plan.protocol_cost import NoiseModel, expected_wingbeats, slope_se_by_set, time_by_kind
from flap_sweep.trials import expand

PLANS = Path(__file__).resolve().parents[2] / 'src' / 'flap_sweep' / 'plans'

BASE = {'name': 't', 'body_configs': ['half', 'tail'], 'wings': [True], 'wind_speeds_mps': [0, 4.0],
        'frequencies_hz': [0, 3.0], 'angles_deg': {'from': -8, 'to': 8, 'count': 5},
        'order': ['body_config', 'wings', 'wind_speed', 'frequency', 'angle'],
        'tare': {'when': 'model', 'drift_offsets': 'wind_on'}}


def test_model_tare_once_per_set_at_the_rigs_reference_angle():
    plan = parse_plan(BASE)
    rig, where = st.UNKNOWN, []
    for spec in expand(plan):
        steps, rig2 = st.trial_steps(plan, spec, rig)
        for s in steps:
            if isinstance(s, st.Tare):
                where.append((spec.set_key(), math.degrees(rig.pitch_rad)))
            rig = st.apply(rig, s, spec=spec, plan=plan)
    keys = [k for k, _ in where]
    assert len(keys) == len(set(keys)) == 2 * 2 * 2       # one per (body, U, f) set
    assert {round(a, 6) for _, a in where} == {-8.0}       # each rig's first angle


def test_model_tare_needs_a_wind_off_still_sweep_per_rig():
    bad = dict(BASE, wind_speeds_mps=[4.0])
    with pytest.raises(PlanError, match='wind-off still'):
        parse_plan(bad)
    with pytest.raises(PlanError, match='post_trial'):
        parse_plan(dict(BASE, tare={'when': 'model', 'post_trial': True}))


def test_stop_grammar():
    plan = parse_plan(dict(BASE, stop=[{'wind_speed_mps': 0, 'se_moment_nm': 2e-4},
                                       {'se_cm': 0.002, 'min_wingbeats': 30, 'max_wingbeats': 180}]))
    specs = expand(plan)
    off = next(s for s in specs if s.wind_off and not s.gliding)
    on = next(s for s in specs if not s.wind_off and not s.gliding)
    assert plan.stop_rule_for(off).se_moment_nm == 2e-4
    assert plan.stop_rule_for(on).se_cm == 0.002
    assert plan.stop_rule_for(next(s for s in specs if s.gliding)) is None
    for bad, why in (({'min_wingbeats': 30}, 'target'), ({'se_cm': -1}, 'se_cm'),
                     ({'se_cm': 0.01, 'min_wingbeats': 90, 'max_wingbeats': 60}, 'more than'),
                     ({'se_cm': 0.01, 'maxwingbeats': 60}, 'unknown'), (['x'], 'mapping')):
        with pytest.raises(PlanError, match=why):
            parse_plan(dict(BASE, stop=bad))


def test_stopping_shortens_windows_in_the_estimate_as_derived():
    noise = NoiseModel(sigma_cycle_nm=2e-3, rho_cycle=0.0)
    plan = parse_plan(dict(BASE, stop={'se_moment_nm': 2.5e-4}))
    spec = next(s for s in expand(plan) if not s.gliding and not s.wind_off)
    assert expected_wingbeats(plan, spec, noise) == 64.0     # (2e-3 / 2.5e-4)^2
    plain = parse_plan(BASE)
    t_stop, t_plain = time_by_kind(plan, expand(plan), noise=noise), time_by_kind(plain, expand(plain), noise=noise)
    n_flap = sum(not s.gliding for s in expand(plan))
    assert t_plain['recording'] - t_stop['recording'] == pytest.approx(n_flap * (180 - 64) / 3.0, rel=1e-9)
    # the SE of a set's slope follows: per-trial variance (sigma^2 / 64 + sigma_off^2) / (q S c)^2
    se_s, se_p = slope_se_by_set(plan, expand(plan), noise), slope_se_by_set(plain, expand(plain), noise)
    k = spec.set_key()
    ratio = math.sqrt((2e-3 ** 2 / 64 + 5e-4 ** 2) / (2e-3 ** 2 / 180 + 5e-4 ** 2))
    assert se_s[k] / se_p[k] == pytest.approx(ratio, rel=1e-9)


def test_paper_fast_has_the_papers_sets_and_angles_in_less_time():
    slow, fast = load_plan(str(PLANS / 'paper.yaml')), load_plan(str(PLANS / 'paper-fast.yaml'))
    ts, tf = expand(slow), expand(fast)
    key = lambda t: (t.set_key(), round(t.pitch_rad, 9), t.trial_id.endswith('v2'))   # noqa: E731
    assert sorted(map(key, ts)) == sorted(map(key, tf))
    noise = NoiseModel()
    a, b = time_by_kind(slow, ts, noise=noise), time_by_kind(fast, tf, noise=noise)
    assert b['total'] < 0.7 * a['total']
    assert b['fan ramps'] < 0.3 * a['fan ramps']


def test_state_machine_runs_a_model_tare_plan_and_retares_at_the_reference_after_a_suspend():
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    from sweep_driver import FakeRig
    from flap_sweep import state_machine as sm
    plan = parse_plan(dict(BASE, body_configs=['half'], n_wingbeats=5, gliding_window_s=1.0))
    trials = expand(plan)
    rig = FakeRig(sm.SweepMachine(plan, trials))
    rig.feed(sm.Start())
    target = next(t for t in trials if t.wind_speed_mps == 4.0 and t.frequency_hz == 3.0
                  and abs(t.pitch_deg - 4.0) < 1e-9)
    rig.run_until(lambda: rig.m.state == 'RECORD' and rig.m.current == target)
    pitch_at_tare = []
    orig = rig.complete

    def complete():
        if isinstance(rig.step, st.Tare):
            pitch_at_tare.append(math.degrees(rig.m.rig.pitch_rad))
        return orig()
    rig.complete = complete
    rig.feed(sm.Suspend(('sensor stale: x',)))
    rig.complete()
    rig.feed(sm.Clear())
    rig.run_to_end()
    assert rig.m.result.success
    assert pitch_at_tare and pitch_at_tare[0] == pytest.approx(-8.0)   # the reference, not 4 deg
    n_sets = len({t.set_key() for t in trials})
    assert len(rig.steps_of(st.Tare)) == n_sets + 1                    # one per set, one after the suspend


def test_shared_offsets_one_offset_serves_after_and_next_before():
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    from sweep_driver import FakeRig
    from flap_sweep import state_machine as sm
    data = dict(BASE, body_configs=['half'], n_wingbeats=5, gliding_window_s=1.0,
                order=['body_config', 'wings', 'wind_speed', 'angle', 'frequency'],
                tare={'when': 'model', 'model_scope': 'wind_speed', 'drift_offsets': 'wind_on',
                      'share_offsets': True})
    plan = parse_plan(data)
    trials = expand(plan)
    n_blocks = len({(t.wind_speed_mps, t.pitch_rad) for t in trials})
    rig = FakeRig(sm.SweepMachine(plan, trials))
    count = [0]
    plain = rig.done_data

    def done_data(step):
        if isinstance(step, st.Offsets):
            count[0] += 1
            return {'offsets': [1e-4 * count[0]] * 6, 'stamp_ns': count[0]}   # under the drift limits
        return plain(step)
    rig.done_data = done_data
    rig.feed(sm.Start())
    rig.run_to_end()
    assert rig.m.result.success
    assert len(rig.steps_of(st.Offsets)) == len(trials) + n_blocks      # not 2 per trial
    assert len(rig.steps_of(st.Tare)) == 2                                 # one per wind speed
    outcomes = [e.outcome['offsets'] for e in rig.of(sm.TrialCompleted)]
    for prev, nxt, a, b in zip(outcomes, outcomes[1:], trials, trials[1:]):
        if a.pitch_rad == b.pitch_rad and a.wind_speed_mps == b.wind_speed_mps:
            assert nxt['before'] == prev['after'] and nxt['before_ns'] == prev['after_ns']
        else:
            assert nxt['before_ns'] > prev['after_ns']                     # a fresh one after a move
    with pytest.raises(PlanError, match='wind_on'):
        parse_plan(dict(BASE, tare={'when': 'model', 'share_offsets': True}))


def test_the_settle_after_spin_down_is_its_own_and_defaults_to_the_offset_time():
    """settle.wings_s waits before the after-offsets; a plan without it keeps tare_s (the lab's)."""
    def wings_settles(settle):
        plan = parse_plan(dict(BASE, settle=settle))
        rig, waits = st.UNKNOWN, set()
        for spec in expand(plan):
            steps, rig = st.trial_steps(plan, spec, rig)
            waits |= {s.seconds for s in steps if isinstance(s, st.Settle) and s.what == 'wings'}
        return waits
    assert wings_settles({'tare_s': 5.0}) == {5.0}
    assert wings_settles({'tare_s': 5.0, 'wings_s': 2.0}) == {2.0}
    with pytest.raises(PlanError, match='wings_s'):
        parse_plan(dict(BASE, settle={'wings_s': -1.0}))


def test_flap_plan_notes_stopping_rules_that_cannot_act_as_written():
    from flap_sweep.plan.protocol_cost import stop_rule_notes
    data = dict(BASE, frequencies_hz=[0, 0.1, 3.0], n_wingbeats={'default': 40, 'slow': 12, 'slow_max_hz': 0.5},
                stop={'se_cm': 0.01, 'min_wingbeats': 20, 'max_wingbeats': 180})
    plan = parse_plan(data)
    trials = expand(plan)
    never, capped = stop_rule_notes(plan, trials)
    n_slow = sum(1 for t in trials if t.frequency_hz == 0.1)
    n_fast = sum(1 for t in trials if t.frequency_hz == 3.0)
    assert never.startswith(f'{n_slow} flapping trials') and '0.1 Hz: 12 <= 20' in never
    assert capped.startswith(f'{n_fast} flapping trials') and '3 Hz: 40 < 180' in capped
    ok = parse_plan(dict(data, frequencies_hz=[0, 3.0], n_wingbeats=180))
    assert stop_rule_notes(ok, expand(ok)) == []
