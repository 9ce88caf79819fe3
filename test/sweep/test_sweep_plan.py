"""Plan validation: a bad plan lists every problem with its key path; the shipped plans pass."""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from flap_sweep.plan import PlanError, load_plan, parse_plan, parse_plan_text
from flap_sweep.trials import expand

PLANS = Path(__file__).resolve().parents[2] / 'src' / 'flap_sweep' / 'plans'

GOOD = {'name': 'ok', 'wind_speeds_mps': [4.0], 'frequencies_hz': [0, 2.0], 'angles_deg': [-4, 4]}


def problems(data) -> list[str]:
    with pytest.raises(PlanError) as info:
        parse_plan(data)
    return info.value.problems


def test_defaults_are_the_papers():
    plan = parse_plan(GOOD)
    assert plan.n_wingbeats == 180 and plan.gliding_window_s == 10.0
    assert plan.wings == (True, False) and plan.body_configs == ('half',)
    assert plan.tare.when == 'new_angle' and plan.tare.post_trial
    assert plan.angles_rad == pytest.approx((math.radians(-4), math.radians(4)))
    assert plan.rig_or_default.chord_m == 0.10


def test_a_bad_plan_lists_every_problem_at_once():
    bad = {
        'name': 'has space',
        'body_configs': ['half', 'half', 7],
        'wings': ['yes'],
        'wind_speeds_mps': [3.0, 9.0, 'fast'],
        'frequencies_hz': [-1, 2.0, 2.0],
        'angles_deg': [-20, 0],
        'n_wingbeats': 0,
        'gliding_window_s': -1,
        'order': ['angle', 'wind_speed'],
        'settle': {'wind_s': -2, 'typo_s': 1},
        'tare': {'when': 'sometimes'},
        'drift': {'policy': 'ignore', 'max_force_n': 0},
        'rig': {'chord_m': -0.1},
        'early_stop': 'yes',
        'colour': 'blue',
    }
    found = problems(bad)
    expected_paths = ['name', 'body_configs', 'body_configs[2]', 'wings', 'wind_speeds_mps[1]',
                      'wind_speeds_mps[2]', 'frequencies_hz[0]', 'frequencies_hz', 'angles_deg[0]',
                      'n_wingbeats', 'gliding_window_s', 'order', 'settle.wind_s', 'settle.typo_s',
                      'tare.when', 'drift.policy', 'drift.max_force_n', 'rig', 'early_stop', 'colour']
    for path in expected_paths:
        assert any(p.startswith(path + ':') for p in found), f'no problem reported for {path}: {found}'
    assert len(found) >= len(expected_paths)
    assert any('9.0 m/s is outside the rig limits' in p for p in found)
    assert any("'half'" in p and 'twice' in p for p in found)


def test_missing_loops_are_named():
    found = problems({'name': 'x'})
    for key in ('wind_speeds_mps', 'frequencies_hz', 'angles_deg'):
        assert any(p.startswith(key + ': missing') for p in found)


def test_angle_range_and_its_problems():
    plan = parse_plan({**GOOD, 'angles_deg': {'from': -16, 'to': 16, 'count': 49}})
    degs = [math.degrees(a) for a in plan.angles_rad]
    assert len(degs) == 49 and degs[0] == pytest.approx(-16) and degs[-1] == pytest.approx(16)
    assert degs[1] - degs[0] == pytest.approx(32 / 48)
    found = problems({**GOOD, 'angles_deg': {'from': -16, 'to': 30, 'count': 1.5, 'step': 1}})
    assert any(p.startswith('angles_deg.to:') for p in found)
    assert any(p.startswith('angles_deg.count:') for p in found)
    assert any(p.startswith('angles_deg.step:') for p in found)


def test_drift_needs_post_trial_offsets_and_never_means_no_tare():
    found = problems({**GOOD, 'tare': {'post_trial': False}, 'drift': {'policy': 'repeat'}})
    assert any(p.startswith('drift:') and 'post_trial' in p for p in found)
    found = problems({**GOOD, 'tare': {'when': 'never', 'post_trial': True}})
    assert any(p.startswith('tare.post_trial:') for p in found)
    assert not parse_plan({**GOOD, 'tare': {'when': 'never'}}).tare.post_trial


def test_yaml_errors_and_files():
    with pytest.raises(PlanError) as info:
        parse_plan_text('name: [unclosed')
    assert info.value.problems[0].startswith('(YAML)')
    with pytest.raises(PlanError) as info:
        load_plan('/nonexistent/plan.yaml')
    assert 'cannot read' in str(info.value)
    with pytest.raises(PlanError):
        parse_plan_text('- a list\n- not a mapping')


def test_the_shipped_plans_are_valid():
    paper = load_plan(str(PLANS / 'paper-populate.yaml'))
    trials = expand(paper)
    # the paper: 49 angles, 3 bodies, with and without wings, 4 speeds x 12 frequencies
    assert len(paper.angles_rad) == 49 and paper.n_wingbeats == 180 and paper.gliding_window_s == 10
    assert len(trials) == 14112
    demo = load_plan(str(PLANS / 'demo.yaml'))
    assert expand(demo)
    assert len(demo.wind_speeds_mps) == 2 and 0.0 in demo.frequencies_hz
    assert len(demo.frequencies_hz) == 3 and len(demo.angles_rad) == 5 and False in demo.wings


def test_flap_plan_check_cli(tmp_path):
    ok = subprocess.run([sys.executable, '-m', 'flap_sweep.cli.plan', '--check', str(PLANS / 'demo.yaml')],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    assert 'trials: 60' in ok.stdout and 'estimated duration' in ok.stdout
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: bad\nwind_speeds_mps: [7]\nfrequencies_hz: [9]\nangles_deg: [0]\nn_wingbeats: -3\n')
    out = subprocess.run([sys.executable, '-m', 'flap_sweep.cli.plan', '--check', str(bad)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and out.stdout == ''
    for path in ('wind_speeds_mps[0]', 'frequencies_hz[0]', 'n_wingbeats'):
        assert path in out.stderr
    assert '3 problem(s)' in out.stderr
