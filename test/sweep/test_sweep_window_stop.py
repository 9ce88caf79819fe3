"""The RECORD step ends a window with a stopping rule where the live analysis says the answer is
known (issue 27), on a hand-driven clock: END after the mark of the last whole wingbeat, the
facts (journal) say why; a stop below min_wingbeats, for another attempt or without a rule
changes nothing; without any stop the window ends at the rule's max_wingbeats."""
from types import SimpleNamespace

import pytest

from flap_sweep import rig_steps as rs
from flap_sweep.plan.model import StopRule
from flap_sweep.rig_view import WindowStop
from flap_sweep.trials import TrialSpec
from flap_sweep.window import NS, SampleCounter, Window, WindowRule
from test_sweep_rig_steps import make_node

F_HZ = 4.0
PERIOD_NS = NS // 4
SPEC = TrialSpec('t1', 'half', True, 4.0, F_HZ, 0.0, 40, 0.0)
RULE = WindowRule.for_spec(StopRule(se_cm=0.01, min_wingbeats=6, max_wingbeats=40), SPEC)


def rig(rule=RULE):
    """A port whose world sends a wingbeat mark every period into the open window."""
    events, warnings = [], []
    cnt = SampleCounter()
    state = SimpleNamespace(window=None, marks=[])

    def open_window(w):
        state.window = w
        events.append(('START', w.start_ns, w.rule))

    def close_window(w):
        events.append(('END', w.end_ns, w.end_reason, w.end_wingbeats))
        state.window = None
    node = make_node(open_window=open_window, close_window=close_window, current_sweep_id=lambda: 's',
                     recorder_expected=lambda: False, stop_rule=lambda spec: rule, counter=cnt,
                     data_timeout_s=0.5,
                     tunnel_state=SimpleNamespace(wind_speed_mps=4.0, wind_speed_setpoint_mps=4.0,
                                                  at_setpoint=True, air_density_kgpm3=1.2))
    node.warn = warnings.append
    start = node.view.now_ns()
    cnt.add_status(start - NS // 10, 0, 1000.0, 1000.0)

    def world():
        now = node.view.now_ns()
        w = state.window
        if w is not None:
            t = start + PERIOD_NS // 2 + len(state.marks) * PERIOD_NS
            if now >= t:
                state.marks.append(t)
                w.add_wingbeat(t)
        cnt.add_status(now, int((now - start) / 1e6), 1000.0, 1000.0)
    return node, world, state, events, warnings


def run(node, world, state, stop_after=None, stop_n=None, key=('s', 't1')):
    """Drive record(); ``stop_after``: once that many marks are in, the analysis's stop arrives
    (stamped at that mark, for ``stop_n`` wingbeats, default one fewer than the marks)."""
    gen = rs.record(node, SPEC)
    sent = False
    for _ in range(100000):
        node.clock.advance(0.005)
        world()
        if stop_after is not None and not sent and len(state.marks) >= stop_after:
            n = stop_n if stop_n is not None else stop_after - 1
            node.view.window_stops[key] = WindowStop('s', 't1', state.marks[stop_after - 1], n,
                                                     'se_target', 0.004, 0.01, 'cm_le')
            sent = True
        try:
            next(gen)
        except StopIteration as done:
            return done.value
    raise AssertionError('record did not end')


def test_the_window_ends_after_the_wingbeat_at_which_the_answer_is_known():
    node, world, state, events, warnings = rig()
    facts = run(node, world, state, stop_after=10)
    margin = int(0.1 / F_HZ * NS)
    assert events[0][2] == RULE
    assert events[1] == ('END', state.marks[9] + margin,
                         'stopped: se_cm 0.004 <= 0.01 after 9 wingbeats', 9)
    assert facts['end_reason'] == 'stopped: se_cm 0.004 <= 0.01 after 9 wingbeats'
    assert facts['n_complete_wingbeats'] == 9 and facts['end_ns'] == state.marks[9] + margin
    assert facts['complete'] is True and not warnings


def test_a_late_stop_still_ends_the_window_at_its_wingbeat():
    """The stop comes after more marks arrived (a slow analysis): END stays after its own mark,
    the window keeps exactly its n whole wingbeats."""
    node, world, state, events, _ = rig()
    stop_mark = 8
    facts = None
    gen = rs.record(node, SPEC)
    for _ in range(100000):
        node.clock.advance(0.005)
        world()
        if len(state.marks) == 12 and ('s', 't1') not in node.view.window_stops and len(events) == 1:
            node.view.window_stops[('s', 't1')] = WindowStop('s', 't1', state.marks[stop_mark - 1], 7,
                                                             'se_target', 0.004, 0.01, 'cm_le')
        try:
            next(gen)
        except StopIteration as done:
            facts = done.value
            break
    assert events[1][1] == state.marks[stop_mark - 1] + int(0.1 / F_HZ * NS)
    assert facts['n_complete_wingbeats'] == 7
    assert facts['mean_period_s'] == pytest.approx(0.25)


@pytest.mark.parametrize('case', ['below_min', 'no_rule', 'other_trial'])
def test_a_stop_that_does_not_hold_leaves_the_window_to_its_count(case):
    node, world, state, events, warnings = rig(rule=None if case == 'no_rule' else RULE)
    key = ('s', 'other') if case == 'other_trial' else ('s', 't1')
    facts = run(node, world, state, stop_after=5 if case == 'below_min' else 10, key=key)
    assert facts['n_complete_wingbeats'] == 40 and facts['end_reason'] == 'count'
    assert events[1][2:] == ('', 0)
    if case == 'below_min':
        assert 'fewer than min_wingbeats 6' in warnings[0]


def test_a_stop_left_from_an_earlier_attempt_is_forgotten_at_start():
    node, world, state, events, _ = rig()
    node.view.window_stops[('s', 't1')] = WindowStop('s', 't1', node.view.now_ns() - NS, 9, 'se_target',
                                                     0.004, 0.01, 'cm_le')
    facts = run(node, world, state)
    assert facts['n_complete_wingbeats'] == 40 and facts['end_reason'] == 'count'


def test_without_an_answer_the_window_ends_at_max_wingbeats():
    rule = WindowRule.for_spec(StopRule(se_cm=0.01, min_wingbeats=6, max_wingbeats=12), SPEC)
    node, world, state, events, _ = rig(rule=rule)
    facts = run(node, world, state)
    assert facts['n_complete_wingbeats'] == 12
    assert events[1][2:] == ('stopped: max_wingbeats 12 reached', 12)


def test_the_rule_of_a_window():
    assert WindowRule.for_spec(None, SPEC) is None
    glide = TrialSpec('g', 'half', True, 4.0, 0.0, 0.0, 0, 1.0)
    assert WindowRule.for_spec(StopRule(se_cm=0.01), glide) is None
    short = TrialSpec('s', 'half', True, 4.0, 4.0, 0.0, 30, 0.0)     # nothing to stop early
    assert WindowRule.for_spec(StopRule(se_cm=0.01, min_wingbeats=30), short) is None
    r = WindowRule.for_spec(StopRule(se_moment_nm=2e-4, min_wingbeats=6, max_wingbeats=180), SPEC)
    assert (r.se_cm, r.se_moment_nm, r.min_wingbeats, r.max_wingbeats) == (0.0, 2e-4, 6, 40)
    w = Window(SPEC, 0, r)
    assert w.stop_at(0, 9, 'x') != ''                     # not after START
    assert 'more than' in w.stop_at(10, 41, 'x')
