"""The test-matrix grammar (angle lists, repeated angles, per-frequency wingbeats, exclusions,
wind-off trials) and the paper plan = the lab's matrix (14,112 trials)."""
import math
from collections import Counter
from pathlib import Path

import pytest

from flap_sweep.plan import PlanError, load_plan, parse_plan
from flap_sweep.trials import expand

PLANS = Path(__file__).resolve().parents[2] / 'src' / 'flap_sweep' / 'plans'
GOOD = {'name': 'ok', 'wind_speeds_mps': [4.0], 'frequencies_hz': [0, 2.0], 'angles_deg': [-4, 4]}


def problems(data) -> list[str]:
    with pytest.raises(PlanError) as info:
        plan = parse_plan(data)
        expand(plan)
    return info.value.problems


def degs(plan):
    return [round(math.degrees(a), 6) for a in plan.angles_rad]


def matlab_colon(a, step, b):
    """MATLAB's a:step:b, written out independently of the plan code."""
    out, k = [], 0
    while a + k * step <= b + 1e-9:
        out.append(round(a + k * step, 6))
        k += 1
    return out


LAB_ANGLES = (matlab_colon(-16, 1.5, -12) + matlab_colon(-12, 1, -8) + matlab_colon(-8, 0.5, 8)
              + matlab_colon(8, 1, 12) + matlab_colon(12, 1.5, 16))


def test_angle_lists_mix_numbers_and_ranges_in_order():
    plan = parse_plan({**GOOD, 'angles_deg': [{'from': 12, 'to': 16, 'step': 1.5}, 0,
                                              {'from': -1.5, 'to': 1.5, 'count': 2}]})
    assert degs(plan) == [12, 13.5, 15, 0, -1.5, 1.5]    # MATLAB's 12:1.5:16 stops at 15
    found = problems({**GOOD, 'angles_deg': [{'from': 12, 'to': 16, 'step': 1.5}, 0,
                                             {'from': -1, 'to': 1, 'count': 3}]})
    assert any(p.startswith('angles_deg:') and '0.0 deg is listed twice' in p and 'duplicate_angles' in p
               for p in found)
    plan = parse_plan({**GOOD, 'duplicate_angles': 'repeat',
                       'angles_deg': [{'from': 4, 'to': 2, 'step': 1}, 2]})
    assert degs(plan) == [4, 3, 2, 2]                # a descending range, then 2 again
    ids = [t.trial_id for t in expand(plan) if t.frequency_hz == 2.0 and t.wings_attached]
    assert ids[-1] == ids[-2] + '-r2' and len(set(ids)) == 4


def test_bad_ranges_name_their_item():
    found = problems({**GOOD, 'angles_deg': [0, {'from': -30, 'to': 1, 'step': 0}, {'to': 3}, 'x']})
    for path in ('angles_deg[1].from', 'angles_deg[1].step', 'angles_deg[2]', 'angles_deg[3]'):
        assert any(p.startswith(path + ':') for p in found), (path, found)


def test_per_frequency_wingbeats():
    plan = parse_plan({**GOOD, 'frequencies_hz': [0, 0.1, 0.5, 2.0, 4.0],
                       'n_wingbeats': {'default': 180, 'slow': 12, 'slow_max_hz': 0.5, 4.0: 90}})
    got = {t.frequency_hz: t.n_wingbeats for t in expand(plan)}
    assert got == {0.0: 0, 0.1: 12, 0.5: 12, 2.0: 180, 4.0: 90}
    found = problems({**GOOD, 'n_wingbeats': {'default': 180, 3.0: 10, 'slow': 12, 'fast': 1}})
    assert any(p.startswith('n_wingbeats.3.0:') for p in found)
    assert any(p.startswith('n_wingbeats.fast:') for p in found)
    assert any(p.startswith('n_wingbeats:') and 'slow_max_hz' in p for p in found)
    assert parse_plan({**GOOD, 'n_wingbeats': 7}).n_wingbeats_at(2.0) == 7


def test_exclusions_must_match_a_trial():
    plan = parse_plan({**GOOD, 'wind_speeds_mps': [3.0, 6.0], 'frequencies_hz': [2.0, 5.0],
                       'exclude': [{'wind_speed_mps': 6.0, 'frequency_hz': 5.0, 'reason': 'too fast'}]})
    combos = {(t.wind_speed_mps, t.frequency_hz) for t in expand(plan)}
    assert combos == {(3.0, 2.0), (3.0, 5.0), (6.0, 2.0)}
    found = problems({**GOOD, 'exclude': [{'wind_speed_mps': 5.0}]})
    assert any(p.startswith('exclude[0]:') and 'matches no trial' in p for p in found)
    found = problems({**GOOD, 'exclude': [{'reason': 'x'}, {'speed': 3}, 'fan']})
    assert all(any(p.startswith(f'exclude[{i}]') for p in found) for i in range(3))


def test_wind_off_trials_are_allowed():
    plan = parse_plan({**GOOD, 'wind_speeds_mps': [0, 4.0]})
    off = [t for t in expand(plan) if t.wind_speed_mps == 0.0]
    assert len(off) == 2 * 2 * 2 and all(t.wind_off for t in off)


def test_wind_on_drift_offsets_and_coefficient_thresholds():
    plan = parse_plan({**GOOD, 'tare': {'drift_offsets': 'wind_on'},
                       'drift': {'max_dcm': 0.01, 'max_dcl': 0.03, 'correct': 'linear'}})
    assert plan.tare.drift_offsets == 'wind_on' and not plan.tare.post_trial
    assert plan.drift.max_dcm == 0.01 and plan.drift.max_dcl == 0.03 and plan.drift.correct == 'linear'
    assert parse_plan(GOOD).drift.max_dcm is None
    found = problems({**GOOD, 'tare': {'drift_offsets': 'wind_on', 'post_trial': True},
                      'drift': {'max_dcm': -1, 'correct': 'quadratic'}})
    for path in ('tare.post_trial', 'drift.max_dcm', 'drift.correct'):
        assert any(p.startswith(path + ':') for p in found), (path, found)


def test_the_paper_plan_is_the_labs_matrix():
    plan = load_plan(str(PLANS / 'paper-populate.yaml'))
    trials = expand(plan)
    # numTrials.m: (length(AoA) * length(freq) * length(speed) - 2 * length(AoA)) * 6
    assert len(LAB_ANGLES) == 49 and len(set(LAB_ANGLES)) == 46
    assert len(trials) == (49 * 10 * 5 - 2 * 49) * 6 == 14112
    assert sorted(degs(plan)) == sorted(LAB_ANGLES)
    assert sorted(plan.frequencies_hz) == [0, 0.1, 2, 2.5, 3, 3.5, 3.75, 4, 4.5, 5]
    assert plan.wind_speeds_mps == (0, 3, 4, 5, 6)
    assert len({t.trial_id for t in trials}) == 14112
    sets = Counter(t.set_key() for t in trials)
    assert len(sets) == 6 * 48 and set(sets.values()) == {49}
    missing = {(u, f) for u in plan.wind_speeds_mps for f in plan.frequencies_hz} - \
        {(k[2], k[3]) for k in sets}
    assert missing == {(6.0, 2.0), (6.0, 5.0)}       # St 0.086 < 0.1, and not obtainable
    assert {t.n_wingbeats for t in trials if t.frequency_hz == 0.1} == {12}
    assert {t.n_wingbeats for t in trials if t.frequency_hz >= 2} == {180}
    repeats = sorted({round(t.pitch_deg, 6) for t in trials if t.trial_id.endswith('-r2')})
    assert repeats == [-8, 8, 12]
    assert sum(t.wind_off for t in trials) == 10 * 49 * 6
    assert plan.tare.drift_offsets == 'wind_on' and plan.drift.max_dcm is not None


def test_progress_shows_half_degrees_and_wind_off():
    import io
    from types import SimpleNamespace as NS
    from flap_sweep.progress_display import ProgressDisplay, format_angle
    assert [format_angle(a) for a in (-7.5, 13.5, 2.0, -0.0, 0.25)] == ['-7.5', '+13.5', '+2', '+0', '+0.25']
    out = io.StringIO()
    spec = NS(trial_id='t', wind_speed_mps=0.0, frequency_hz=0.1, pitch_rad=math.radians(-7.5),
              wings_attached=True)
    ProgressDisplay(out, tty=False).feedback(NS(trial_index=0, n_trials=14112, spec=spec, state='RECORD',
                                                eta_s=338 * 3600.0))
    line = out.getvalue()
    assert 'wind off, f 0.1 Hz, alpha -7.5 deg' in line and 'ETA 338:00:00' in line
