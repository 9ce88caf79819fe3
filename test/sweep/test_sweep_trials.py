"""Plan expansion: order, stable ids, specs on the wire's terms, the duration estimate."""
import math

import pytest

from flap_sweep import steps as st
from flap_sweep.plan import parse_plan
from flap_sweep.trials import count_changes, estimate_duration_s, expand, trial_id

BASE = {'name': 'x', 'body_configs': ['half', 'tail'], 'wings': [True, False],
        'wind_speeds_mps': [3.0, 5.0], 'frequencies_hz': [0.0, 2.0], 'angles_deg': [-8, 0, 8],
        'n_wingbeats': 10, 'gliding_window_s': 2.0}


def test_expansion_is_the_full_product_in_loop_order():
    plan = parse_plan(BASE)
    trials = expand(plan)
    assert len(trials) == 2 * 2 * 2 * 2 * 3
    # default order: body, wings, wind, angle, frequency (outermost first)
    first = [(t.body_config, t.wings_attached, t.wind_speed_mps, round(t.pitch_deg), t.frequency_hz)
             for t in trials[:7]]
    assert first == [('half', True, 3.0, -8, 0.0), ('half', True, 3.0, -8, 2.0), ('half', True, 3.0, 0, 0.0),
                     ('half', True, 3.0, 0, 2.0), ('half', True, 3.0, 8, 0.0), ('half', True, 3.0, 8, 2.0),
                     ('half', True, 5.0, -8, 0.0)]
    assert len({t.trial_id for t in trials}) == len(trials)


def test_ids_do_not_depend_on_the_order():
    a = expand(parse_plan(BASE))
    b = expand(parse_plan({**BASE, 'order': ['angle', 'frequency', 'wind_speed', 'wings', 'body_config']}))
    assert {t.trial_id: t for t in a} == {t.trial_id: t for t in b}
    assert [t.trial_id for t in a] != [t.trial_id for t in b]
    assert trial_id('half', False, 3.0, 2.5, math.radians(-8)) == 'half-body-U3.00-f2.50-a-08.000'
    assert trial_id('half', True, 3.0, 0.0, -0.0) == 'half-wings-U3.00-f0.00-a+00.000'


def test_specs_gliding_and_flapping():
    trials = expand(parse_plan(BASE))
    glide = [t for t in trials if t.frequency_hz == 0.0]
    flap = [t for t in trials if t.frequency_hz > 0.0]
    assert all(t.n_wingbeats == 0 and t.duration_s == 2.0 for t in glide)
    assert all(t.n_wingbeats == 10 and t.duration_s == 0.0 for t in flap)
    assert {round(t.pitch_rad, 12) for t in trials} == {round(math.radians(a), 12) for a in (-8, 0, 8)}


def test_outermost_wind_changes_less_than_innermost():
    out = count_changes(expand(parse_plan({**BASE, 'order': ['body_config', 'wings', 'wind_speed', 'angle', 'frequency']})))
    inn = count_changes(expand(parse_plan({**BASE, 'order': ['body_config', 'wings', 'angle', 'frequency', 'wind_speed']})))
    assert out['wind_speed'] == 7 and out['wings'] == 3 and out['body_config'] == 1
    assert inn['wind_speed'] == 2 * 2 * 3 * 2 * 2 - 1


def test_duration_estimate_by_hand():
    # one gliding trial, no tares, known estimate speeds: every term computed here by hand
    plan = parse_plan({'name': 'h', 'body_configs': ['half'], 'wings': [True], 'wind_speeds_mps': [4.0],
                       'frequencies_hz': [2.0], 'angles_deg': [10.0], 'n_wingbeats': 9,
                       'tare': {'when': 'never'},
                       'settle': {'wind_s': 3, 'pitch_s': 2, 'wingbeat_s': 1, 'tare_s': 0, 'rig_change_s': 4},
                       'estimate': {'wind_ramp_mps_per_s': 2.0, 'pitch_rate_deg_per_s': 5.0,
                                    'wingbeat_ramp_hz_per_s': 1.0, 'tare_s': 1.0, 'rig_change_s': 10.0,
                                    'overhead_s': 0.0}})
    trials = expand(plan)
    # stop wings (0 Hz from unknown=0: 0 s), rig change 10 + settle 4, wind 4/2 = 2 + 3,
    # pitch 10/5 = 2 + 2, spin up 2/1 = 2 + 1, window (9+1)/2 + margin 0.05, spin down 2,
    # wind off at the end 4/2 = 2
    expected = 0 + 14 + 5 + 4 + 3 + (5 + 0.05) + 2 + 2
    assert estimate_duration_s(plan, trials) == pytest.approx(expected)
    assert st.record_time_s(trials[0]) == pytest.approx(5.05)


def test_serpentine_order_reverses_inner_loops_on_every_other_pass():
    plan = parse_plan({**BASE, 'body_configs': ['half'], 'wings': [True],
                       'order': ['body_config', 'wings', 'angle', 'wind_speed', 'frequency'], 'serpentine': True})
    trials = expand(plan)
    plain = expand(parse_plan({**BASE, 'body_configs': ['half'], 'wings': [True],
                               'order': ['body_config', 'wings', 'angle', 'wind_speed', 'frequency']}))
    assert sorted(t.trial_id for t in trials) == sorted(t.trial_id for t in plain)
    seq = [(round(t.pitch_deg), t.wind_speed_mps, t.frequency_hz) for t in trials]
    assert seq[:6] == [(-8, 3.0, 0.0), (-8, 3.0, 2.0), (-8, 5.0, 2.0), (-8, 5.0, 0.0),
                       (0, 5.0, 0.0), (0, 5.0, 2.0)]
    # across every boundary at most the changed loop and the ones inside it differ; the
    # frequency never changes at a wind or angle boundary
    for a, b in zip(seq, seq[1:]):
        if a[:2] != b[:2]:
            assert a[2] == b[2]
    changes = lambda ts: sum(x.frequency_hz != y.frequency_hz for x, y in zip(ts, ts[1:]))  # noqa: E731
    assert changes(trials) < changes(plain)
