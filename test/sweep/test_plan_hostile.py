"""Hostile or broken plans: every one is a PlanError naming the problem, never another
exception, and nothing is expanded before it is counted (issue 24)."""
import copy
import math
import subprocess
import sys
import time

import pytest

from flap_sweep.plan import PlanError, parse_plan, parse_plan_text
from flap_sweep.plan.model import MAX_PLAN_BYTES, MAX_TRIALS
from flap_sweep.trials import expand

GOOD = {
    'name': 'ok', 'body_configs': ['half'], 'wings': [True, False], 'wind_speeds_mps': [0, 4.0],
    'frequencies_hz': [0, 2.0], 'angles_deg': [-4, {'from': 0, 'to': 4, 'step': 2}],
    'n_wingbeats': {'default': 20, 'slow': 4, 'slow_max_hz': 0.5, 2.0: 30},
    'gliding_window_s': 2.0,
    'settle': {'wind_s': 1.0}, 'tare': {'when': 'new_angle', 'post_trial': True},
    'drift': {'max_force_n': 0.1, 'max_dcm': 0.01, 'max_repeats': 1},
    'suspenders': {'wind_band_mps': 0.3, 'max_trips_per_trial': 3},
    'estimate': {'wind_ramp_mps_per_s': 0.5, 'tare_s': 1.0},
    'rig': {'chord_m': 0.1, 'amplitude_rad': 0.5, 'sensor_rpy_rad': [0, 0, 0]},
    'exclude': [{'wind_speed_mps': 0, 'frequency_hz': 2.0, 'reason': 'x'}],
}

# values a careless or hostile plan might carry where a number, a list or a word belongs
BAD_VALUES = [math.inf, -math.inf, math.nan, None, [], {}, 'x', 1e308, -1, 10 ** 30, [[1]],
              {'a': 1}, True, [math.nan], {'from': math.inf, 'to': 1, 'step': 1},
              {'from': 0, 'to': 1, 'count': math.inf}, {'from': 0, 'to': 1, 'step': math.nan}]


def _paths(data, prefix=()):
    """Every key path of ``data`` (mappings and list items)."""
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        yield prefix + (key,)
        yield from _paths(value, prefix + (key,))


def _with(data, path, value):
    out = copy.deepcopy(data)
    target = out
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return out


def test_the_base_plan_is_good():
    assert len(expand(parse_plan(GOOD))) > 0


@pytest.mark.parametrize('bad', BAD_VALUES, ids=repr)
def test_any_bad_value_anywhere_is_a_plan_error(bad):
    """parse_plan and expand raise nothing but PlanError whatever value sits at any key."""
    for path in list(_paths(GOOD)):
        plan = _with(GOOD, path, bad)
        try:
            expand(parse_plan(plan))
        except PlanError:
            pass
        except Exception as exc:   # noqa: BLE001 -- the point: nothing else may escape
            pytest.fail(f'{path} = {bad!r}: {type(exc).__name__}: {exc}')


@pytest.mark.parametrize('text, where', [
    ('n_wingbeats: .inf', 'n_wingbeats'),
    ('n_wingbeats: .nan', 'n_wingbeats'),
    ('n_wingbeats: {default: .inf}', 'n_wingbeats.default'),
    ('n_wingbeats: {2.0: .nan}', 'n_wingbeats.2.0'),
    ('drift: {max_repeats: .inf}', 'drift.max_repeats'),
    ('suspenders: {max_trips_per_trial: -.inf}', 'suspenders.max_trips_per_trial'),
])
def test_non_finite_numbers_are_named(text, where):
    base = 'name: t\nwind_speeds_mps: [4]\nfrequencies_hz: [2.0]\nangles_deg: [0]\n'
    with pytest.raises(PlanError) as info:
        parse_plan_text(base + text)
    assert any(p.startswith(where + ':') and 'finite' in p for p in info.value.problems), info.value.problems


def test_a_tiny_step_is_refused_before_it_is_expanded():
    start = time.process_time()
    with pytest.raises(PlanError) as info:
        parse_plan_text('wind_speeds_mps: [4]\nfrequencies_hz: [2]\n'
                        'angles_deg: {from: -16, to: 16, step: 1e-9}\n')
    assert time.process_time() - start < 2.0       # counted, not expanded (3.2e10 angles)
    assert any(p.startswith('angles_deg.step:') and 'angles' in p for p in info.value.problems)


def test_many_ranges_together_are_refused_early():
    items = ', '.join('{from: -16, to: 16, count: 10000}' for _ in range(50))
    with pytest.raises(PlanError, match='more than 10000 angles'):
        parse_plan_text(f'wind_speeds_mps: [4]\nfrequencies_hz: [2]\nangles_deg: [{items}]\n'
                        'duplicate_angles: repeat\n')


def test_a_matrix_beyond_the_trial_limit_is_refused_by_its_count():
    winds = [round(0.01 * i, 2) for i in range(600)]
    freqs = [round(0.01 * i, 2) for i in range(500)]
    start = time.process_time()
    with pytest.raises(PlanError) as info:
        parse_plan({'wind_speeds_mps': winds, 'frequencies_hz': freqs, 'angles_deg': [0, 1]})
    assert time.process_time() - start < 2.0
    assert any(p.startswith('(matrix):') and f'more than {MAX_TRIALS}' in p and '1200000 trials' in p
               for p in info.value.problems), info.value.problems


def test_an_alias_bomb_is_refused():
    lines = ['a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]']
    for i in range(1, 9):
        prev = f'*a{i - 1}'
        lines.append(f'a{i}: &a{i} [{", ".join([prev] * 10)}]')
    text = 'x:\n' + '\n'.join('  ' + line for line in lines) + '\nwind_speeds_mps: [4]\n'
    start = time.process_time()
    with pytest.raises(PlanError, match='aliases'):
        parse_plan_text(text)
    assert time.process_time() - start < 5.0


def test_a_recursive_alias_and_deep_nesting_and_a_huge_text_are_plan_errors():
    with pytest.raises(PlanError):
        parse_plan_text('angles_deg: &a [*a]\n')
    with pytest.raises(PlanError):
        parse_plan_text('angles_deg: ' + '[' * 20000 + ']' * 20000 + '\n')
    with pytest.raises(PlanError, match='more than'):
        parse_plan_text('name: x\n' + '#' * MAX_PLAN_BYTES + '\n')
    with pytest.raises(PlanError):
        parse_plan_text(b'name: x\n')   # bytes are not text


def test_flap_plan_check_refuses_a_tiny_step_at_once(tmp_path):
    plan = tmp_path / 'tiny_step.yaml'
    plan.write_text('name: tiny\nwind_speeds_mps: [4]\nfrequencies_hz: [2]\n'
                    'angles_deg: {from: -16, to: 16, step: 1e-9}\n')
    out = subprocess.run([sys.executable, '-m', 'flap_sweep.cli.plan', '--check', str(plan)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode != 0
    assert 'angles_deg.step' in out.stdout + out.stderr


def test_load_plan_reads_a_bounded_amount(tmp_path):
    from flap_sweep.plan import load_plan
    with pytest.raises(PlanError, match='more than'):
        load_plan('/dev/zero')
    binary = tmp_path / 'x.yaml'
    binary.write_bytes(b'\xff\xfe\x00name: x')
    with pytest.raises(PlanError, match='UTF-8'):
        load_plan(str(binary))
