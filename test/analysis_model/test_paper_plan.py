"""plans/paper.yaml is the matrix the lab analysed (flapper.m, compareStabilityUI.m); the
populate-script variant stays as plans/paper-populate.yaml. The lab's lists are written out here
from the MATLAB code, independently of the plan's range grammar."""
import math
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest

from flap_sweep.plan import PlanError, parse_plan_text
from flap_sweep.plan import load_plan
from flap_sweep.trials import expand, repeat_and_replicate

PLANS = Path(__file__).resolve().parents[2] / 'src' / 'flap_sweep' / 'plans'


def matlab_range(lo, step, hi):
    """MATLAB's lo:step:hi, written out (lo, lo+step, ... not beyond hi)."""
    out, k = [], 0
    while lo + k * step <= hi + 1e-9:
        out.append(round(lo + k * step, 9))
        k += 1
    return out


# flapper.m: obj.angles = [-16:1.5:-13 -12:1:-9 -8:0.5:8 9:1:12 13:1.5:16]
FLAPPER_ANGLES = (matlab_range(-16, 1.5, -13) + matlab_range(-12, 1, -9) + matlab_range(-8, 0.5, 8)
                  + matlab_range(9, 1, 12) + matlab_range(13, 1.5, 16))
# flapper.m: obj.freqs = ["0 Hz", ..., "5 Hz", "2 Hz v2", "4 Hz v2"]
FLAPPER_FREQS = ['0 Hz', '0.1 Hz', '2 Hz', '2.5 Hz', '3 Hz', '3.5 Hz', '3.75 Hz', '4 Hz', '4.5 Hz',
                 '5 Hz', '2 Hz v2', '4 Hz v2']


def lab_sets(u):
    """compareStabilityUI.m: freqs(1:end-4) at 6 m/s, every recorded set elsewhere."""
    return FLAPPER_FREQS[:-4] if u == 6 else FLAPPER_FREQS


def label(t):
    _, rep = repeat_and_replicate(t.trial_id)
    return f'{t.frequency_hz:g} Hz' + (f' v{rep}' if rep > 1 else '')


@pytest.fixture(scope='module')
def paper():
    plan = load_plan(str(PLANS / 'paper.yaml'))
    return plan, expand(plan)


def test_angles_are_flappers(paper):
    plan, trials = paper
    assert len(FLAPPER_ANGLES) == 47 and FLAPPER_ANGLES[0] == -16 and FLAPPER_ANGLES[-1] == 16
    assert [round(math.degrees(a), 6) for a in plan.angles_rad] == FLAPPER_ANGLES
    per_set = defaultdict(list)
    for t in trials:
        per_set[(t.body_config, t.wings_attached, t.wind_speed_mps, label(t))].append(round(t.pitch_deg, 6))
    assert all(sorted(v) == FLAPPER_ANGLES for v in per_set.values())


def test_frequencies_per_speed_and_replicates(paper):
    plan, trials = paper
    assert plan.wind_speeds_mps == (0, 3, 4, 5, 6)
    by_u = defaultdict(set)
    for t in trials:
        by_u[t.wind_speed_mps].add(label(t))
    for u in (0, 3, 4, 5, 6):
        assert by_u[u] == set(lab_sets(u)), u
    assert by_u[6] == {'0 Hz', '0.1 Hz', '2 Hz', '2.5 Hz', '3 Hz', '3.5 Hz', '3.75 Hz', '4 Hz'}
    # the replicates are their own trials (ids end in -v2), never a repeat of the first run's id
    v2 = [t for t in trials if repeat_and_replicate(t.trial_id)[1] == 2]
    assert {t.frequency_hz for t in v2} == {2.0, 4.0} and all(t.trial_id.endswith('-v2') for t in v2)
    assert len({t.trial_id for t in trials}) == len(trials)
    # the v2 run of an angle comes after every other frequency of that angle (main.m)
    first = [t for t in trials if t.body_config == 'half' and t.wings_attached and t.wind_speed_mps == 3]
    at0 = [label(t) for t in first if abs(t.pitch_deg) < 1e-9]
    assert at0[-2:] == ['2 Hz v2', '4 Hz v2'] and len(at0) == 12


def test_counts(paper):
    _, trials = paper
    sets = Counter((t.body_config, t.wings_attached, t.wind_speed_mps, label(t)) for t in trials)
    assert set(sets.values()) == {47}
    assert len(sets) == 6 * (12 * 4 + 8) == 336
    assert len(trials) == 15792
    assert sum(repeat_and_replicate(t.trial_id)[1] > 1 for t in trials) == 4 * 2 * 47 * 6
    assert {t.n_wingbeats for t in trials if t.frequency_hz == 0.1} == {12}


def test_the_populate_variant_is_kept():
    plan = load_plan(str(PLANS / 'paper-populate.yaml'))
    trials = expand(plan)
    assert len(trials) == 14112 and len(plan.angles_rad) == 49
    assert not any(repeat_and_replicate(t.trial_id)[1] > 1 for t in trials)


def test_flap_plan_check_prints_both_counts():
    out = subprocess.run([sys.executable, '-m', 'flap_sweep.cli.plan', '--check', str(PLANS / 'paper.yaml')],
                         capture_output=True, text=True, check=True).stdout
    assert 'trials: 15792' in out and '2256 trials (-v2), 13536 without them' in out


BASE = 'wind_speeds_mps: [3.0]\nangles_deg: [0, 2]\n'


def test_grammar_duplicate_frequencies():
    with pytest.raises(PlanError, match='listed twice'):
        parse_plan_text(BASE + 'frequencies_hz: [2.0, 2.0]\n')
    plan = parse_plan_text(BASE + 'frequencies_hz: [2.0, 3.0, 2.0]\nduplicate_frequencies: repeat\nwings: [true]\n')
    ids = [t.trial_id for t in expand(plan)]
    assert sum(i.endswith('-v2') for i in ids) == 2 and len(set(ids)) == 6
    # replicate: 2 leaves out only the repeat, replicate: 1 only the first run
    plan = parse_plan_text(BASE + 'frequencies_hz: [2.0, 2.0]\nduplicate_frequencies: repeat\nwings: [true]\n'
                           'exclude: [{frequency_hz: 2.0, replicate: 2}]\n')
    assert not any(t.trial_id.endswith('-v2') for t in expand(plan)) and len(expand(plan)) == 2
    with pytest.raises(PlanError, match='replicate'):
        parse_plan_text(BASE + 'frequencies_hz: [2.0]\nexclude: [{replicate: 0}]\n')
    with pytest.raises(PlanError, match='matches no trial'):
        expand(parse_plan_text(BASE + 'frequencies_hz: [2.0]\nexclude: [{replicate: 2}]\n'))


@pytest.mark.parametrize('name', ['paper.yaml', 'paper-populate.yaml'])
def test_the_model_law_over_the_plans_own_points(name):
    """docs/paper-results.md: the full QSBE model's power law at the plan's flapping wind-on sets
    (first runs), with the paper's a0 = -0.030/deg, is -0.085 St^1.74 - 0.028 per degree (the
    paper: -0.082 St^1.77 - 0.028); the README's former -0.076 St^1.66 was another matrix."""
    from flap_analysis import qsbe
    from flap_analysis.stability import power_law_fit
    from flap_common.rig import Rig
    rig = Rig()
    plan = load_plan(str(PLANS / name))
    sets = sorted({(t.wind_speed_mps, t.frequency_hz) for t in expand(plan) if t.wind_speed_mps > 0
                   and t.frequency_hz > 0 and repeat_and_replicate(t.trial_id)[1] == 1})
    assert len(sets) == 34          # 3 speeds x 9 frequencies + 7 at 6 m/s (either plan)
    st = np.array([rig.strouhal(f, u) for u, f in sets])
    a0 = -0.030 / (math.pi / 180)
    fit = power_law_fit(st, a0 * np.asarray(qsbe.slope_factor_full(st, rig.amplitude_rad, rig.span_ratio)))
    deg = math.pi / 180
    assert (round(fit.a * deg, 3), round(fit.b, 2), round(fit.c * deg, 3)) == (-0.085, 1.74, -0.028)
