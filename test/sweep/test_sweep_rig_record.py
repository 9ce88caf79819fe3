"""One rule for the sweep's record of the rig (steps.apply) and one table for its phases
(flap_sweep.phases): the step list, the ETA and the machine agree on the rig; a phase change
outside the table raises."""
import ast
import math
from pathlib import Path

import pytest

from flap_sweep import phases
from flap_sweep import state_machine as sm
from flap_sweep import steps as st
from flap_sweep.phases import IllegalTransition, Phase
from flap_sweep.trials import expand
from sweep_driver import FakeRig
from test_sweep_state_machine import make_plan

SRC = Path(__file__).resolve().parents[2] / 'src' / 'flap_sweep' / 'flap_sweep'


def run_checking_the_record(plan, suspend_in_first_record=False):
    """Drive a sweep; at the end of every trial the machine's rig must be the rig trial_steps
    predicted for it (both come from steps.apply)."""
    trials = expand(plan)
    m = sm.SweepMachine(plan, trials)
    rig = FakeRig(m)
    rig.feed(sm.Start())
    checked, suspended = 0, not suspend_in_first_record
    while not m.done:
        if not suspended and m.recording:
            suspended = True
            rig.feed(sm.Suspend(('sensor stale: x',)))
            rig.complete()
            rig.feed(sm.Clear())
            continue
        last_step = m.phase == Phase.TRIAL and m.current is not None and m.step_i == len(m.steps) - 1
        expect = m._rig_after_current
        rig.complete()
        if last_step:
            assert m.rig == expect, f'trial {m.completed_specs[-1:]}: {m.rig} != {expect}'
            checked += 1
    return checked


@pytest.mark.parametrize('tare', [{'when': 'new_angle'}, {'when': 'every_trial', 'post_trial': False},
                                  {'when': 'never'}, {'when': 'once', 'post_trial': False}])
def test_the_machine_records_the_rig_the_step_list_predicted(tare):
    plan = make_plan(angles_deg=[-4.0, 0.0, 4.0], frequencies_hz=[0.0, 2.0], wings=[True, False], tare=tare)
    assert run_checking_the_record(plan) == len(expand(plan))


def test_a_once_re_tare_at_the_trials_own_angle_is_recorded_alike():
    # the redo of the first trial re-tares at the first angle, which is also this trial's
    plan = make_plan(angles_deg=[-4.0, 4.0], frequencies_hz=[0.0], wings=[False], wind_speeds_mps=[0.0],
                     tare={'when': 'once'})
    assert run_checking_the_record(plan, suspend_in_first_record=True) == 2


def test_make_safe_forgets_pitch_tare_and_an_unknown_wind():
    held = st.RigState('half', True, 4.0, math.radians(2), 2.0, ('half', True, 0.0), True, None)
    after = st.apply(held, st.MakeSafe(False, 'x'))
    assert (after.frequency_hz, after.wind_speed_mps, after.pitch_rad, after.tare_key, after.tared) == \
        (0.0, None, None, None, False)
    assert st.apply(held, st.MakeSafe(True, 'x')).wind_speed_mps == 0.0


def test_steps_and_trials_do_not_import_each_other():
    def imports(name):
        tree = ast.parse((SRC / name).read_text())
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                found.add(node.module)
                found.update(f'{node.module}.{a.name}' for a in node.names)
        return found
    assert not {m for m in imports('steps.py') if m.startswith('flap_sweep.trials')}
    assert 'flap_sweep.spec' in imports('steps.py')


def test_every_phase_has_a_row_and_terminal_phases_go_nowhere():
    assert set(phases.TRANSITIONS) == set(Phase)
    assert all(not phases.TRANSITIONS[p] for p in phases.TERMINAL)
    assert Phase.TRIAL == 'TRIAL' and phases.CATEGORY[Phase('SAFING')] == 'make-safe'


def test_an_illegal_transition_raises_naming_it():
    with pytest.raises(IllegalTransition, match=r'DONE -> TRIAL is not in phases.TRANSITIONS'):
        phases.check(Phase.DONE, Phase.TRIAL)
    m = sm.SweepMachine(make_plan(), expand(make_plan()))
    with pytest.raises(IllegalTransition, match='IDLE -> SUSPENDED'):
        m._enter(Phase.SUSPENDED)
    assert m.phase == Phase.IDLE


def test_no_bare_phase_strings_in_the_sweep_core():
    names = {p.value for p in Phase}
    for name in ('state_machine.py', 'sweep_health.py', 'ros/sweep_node.py'):
        tree = ast.parse((SRC / name).read_text())
        bare = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and n.value in names]
        assert not bare, f'{name}: phase names as strings {bare}: use flap_sweep.phases.Phase'
