"""Where a protocol's hours go, and the slope SE it buys (issue 27, first part): the time by
kind of step adds up to the sweep's own estimate, and the expected SE is the OLS formula
worked by hand."""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from flap_sweep.plan import parse_plan
from flap_sweep.plan.estimate import survey
from flap_sweep.plan.protocol_cost import (AIR_DENSITY_KGPM3, KINDS, NoiseModel, slope_se_by_set,
                                           time_by_kind)
from flap_sweep.trials import expand

PLANS = Path(__file__).resolve().parents[2] / 'src' / 'flap_sweep' / 'plans'
PLAN = {'name': 'cost', 'wind_speeds_mps': [4.0], 'frequencies_hz': [0, 2.0],
        'angles_deg': [-4, 0, 4], 'n_wingbeats': 20, 'gliding_window_s': 5.0}


@pytest.mark.parametrize('data', [PLAN, dict(PLAN, wind_speeds_mps=[0.0, 4.0], serpentine=True)])
def test_time_by_kind_adds_up_to_the_estimate(data):
    plan = parse_plan(data)
    trials = expand(plan)
    t = time_by_kind(plan, trials)
    assert t['total'] == pytest.approx(survey(plan, trials)['duration_s'], rel=1e-12)
    assert sum(t[k] for k in KINDS) == pytest.approx(t['total'], rel=1e-12)
    settles = sum(v for k, v in t.items() if k.startswith('settle:'))
    assert settles == pytest.approx(t['settles'], rel=1e-12) and settles > 0
    # recording: every window plus the per-step overhead of its Record step
    record = survey(plan, trials)['record_s'] + len(trials) * plan.estimate.overhead_s
    assert t['recording'] == pytest.approx(record, rel=1e-12)


def test_slope_se_is_the_ols_formula():
    plan = parse_plan(PLAN)
    noise = NoiseModel(sigma_cycle_nm=3e-3, sigma_glide_nm=2e-3, tau_glide_s=0.1,
                       sigma_offset_nm=1e-3)
    se = slope_se_by_set(plan, expand(plan), noise)
    rig = plan.rig_or_default
    scale = 0.5 * AIR_DENSITY_KGPM3 * 4.0 ** 2 * rig.wing_area_m2 * rig.chord_m
    sxx = 2 * 4.0 ** 2                                       # angles -4, 0, 4 deg
    var_flap = (3e-3 ** 2 / 20 + 1e-3 ** 2) / scale ** 2
    var_glide = (2e-3 ** 2 * 0.1 / 5.0 + 1e-3 ** 2) / scale ** 2
    # equal variances: sum (a - a_bar)^2 var / sxx^2 = var / sxx
    assert se[('half', True, 4.0, 2.0)] == pytest.approx(math.sqrt(var_flap / sxx), rel=1e-12)
    assert se[('half', True, 4.0, 0.0)] == pytest.approx(math.sqrt(var_glide / sxx), rel=1e-12)
    more = parse_plan(dict(PLAN, n_wingbeats=80))
    se_more = slope_se_by_set(more, expand(more), NoiseModel(sigma_cycle_nm=3e-3, sigma_offset_nm=0.0))
    se_less = slope_se_by_set(plan, expand(plan), NoiseModel(sigma_cycle_nm=3e-3, sigma_offset_nm=0.0))
    key = ('half', True, 4.0, 2.0)
    assert se_more[key] == pytest.approx(se_less[key] / 2, rel=1e-12)   # 4x the wingbeats


def test_wind_off_sets_have_no_slope_se():
    plan = parse_plan(dict(PLAN, wind_speeds_mps=[0.0]))
    assert all(math.isnan(v) for v in slope_se_by_set(plan, expand(plan), NoiseModel()).values())


def test_flap_plan_check_and_compare_print_the_breakdown():
    demo, paper = str(PLANS / 'demo.yaml'), str(PLANS / 'paper.yaml')
    run = lambda *a: subprocess.run([sys.executable, '-m', 'flap_sweep.cli.plan', *a],  # noqa: E731
                                    capture_output=True, text=True, timeout=300)
    out = run('--check', demo)
    assert out.returncode == 0, out.stderr
    rows = [r.strip() for r in out.stdout.split('where the hours go:')[1].splitlines()]
    for kind in ('recording', 'fan ramps', 'wingbeat ramps', 'settles', 'total'):
        assert any(r.startswith(kind) for r in rows), kind
    assert not any(r.startswith('offsets') for r in rows)     # the demo takes no offsets: no row
    out = run('--compare', demo, demo)
    assert out.returncode == 0, out.stderr
    assert '= 100.0 % of A' in out.stdout and 'median 1.000' in out.stdout
    bad = run('--compare', demo, paper, '--sigma-cycle-nm', 'nan')
    assert bad.returncode == 2 and 'sigma-cycle-nm' in bad.stderr
