"""The sweep with wind-on drift offsets, drift thresholds in coefficient units, wind-off (U = 0)
trials, and the incremental ETA (O(1) per trial, equal to the full estimate)."""
import math

import pytest

from flap_common.rig import Rig
from flap_sweep import state_machine as sm
from flap_sweep import steps as st
from flap_sweep.drift import coefficient_drift
from flap_sweep.plan import load_plan, parse_plan
from flap_sweep.plan.estimate import EtaTracker
from flap_sweep.trials import expand
from sweep_driver import FakeRig
from test_sweep_plan_matrix import PLANS

SETTLE = {'wind_s': 1.0, 'pitch_s': 1.0, 'wingbeat_s': 1.0, 'tare_s': 1.0, 'resume_s': 2.0,
          'rig_change_s': 1.0}


def make_plan(**over):
    data = {'name': 't', 'body_configs': ['half'], 'wings': [True], 'wind_speeds_mps': [4.0],
            'frequencies_hz': [2.0], 'angles_deg': [0.0], 'n_wingbeats': 5, 'gliding_window_s': 1.0,
            'settle': SETTLE, 'tare': {'drift_offsets': 'wind_on'}}
    data.update(over)
    return parse_plan(data)


class OffsetsRig(FakeRig):
    """Answers Offsets steps with ``wind_on(n, when)`` and a stamp; tares with their stamp too."""

    def __init__(self, machine, wind_on=lambda n, when: [0.0] * 6, **kw):
        super().__init__(machine, **kw)
        self.wind_on = wind_on
        self.n_offsets = 0
        self.clock = 0

    def done_data(self, step):
        self.clock += 1_000_000_000
        if isinstance(step, st.Offsets):
            self.n_offsets += 1
            return {'offsets': self.wind_on(self.n_offsets, step.when), 'stamp_ns': self.clock}
        if isinstance(step, st.Record):
            return {'start_ns': self.clock, 'end_ns': self.clock + 1, 'air_density_kgpm3': 1.2}
        return super().done_data(step)


def start(plan, **kw):
    trials = expand(plan)
    rig = OffsetsRig(sm.SweepMachine(plan, trials), **kw)
    rig.feed(sm.Start())
    return rig, trials


def test_wind_on_offsets_bracket_each_trial_without_fan_ramps():
    rig, trials = start(make_plan(frequencies_hz=[0.0, 2.0, 3.0]))
    rig.run_to_end()
    steps = [e.step for e in rig.of(sm.Do)]
    # one wind-off tare at the angle, then the wind stays on: before -> spin up -> record ->
    # spin down -> after, for every frequency
    assert [s.wind_speed_mps for s in steps if isinstance(s, st.SetWind)] == [0.0, 4.0, 0.0]
    assert len([s for s in steps if isinstance(s, st.Tare)]) == 1
    per_trial = []
    for s in steps:
        if isinstance(s, st.Offsets):
            per_trial.append(s.when)
    assert per_trial == ['before', 'after'] * 3
    # the offsets are taken with the wings still: no Offsets step between a spin-up and its spin-down
    running = False
    for s in steps:
        if isinstance(s, st.SetWingbeat):
            running = s.frequency_hz != 0.0
        if isinstance(s, st.Offsets):
            assert not running
    done = rig.of(sm.TrialCompleted)
    assert len(done) == 3 and all(c.outcome['offsets']['method'] == 'wind_on' for c in done)
    b = done[0].outcome['offsets']
    assert b['before_ns'] < b['after_ns'] and b['correct'] == 'none'


def test_a_drift_within_n_m_but_beyond_max_dcm_repeats_the_trial():
    rig_ = Rig()
    q = 0.5 * 1.2 * 4.0 ** 2
    dty = 0.004                                         # below max_torque_nm 0.005 ...
    dcm, _ = coefficient_drift([0] * 6, [0, 0, 0, 0, dty, 0], 0.0, q, rig_)
    assert dcm == pytest.approx(dty / (q * rig_.wing_area_m2 * rig_.chord_m))   # ... but dC_M = 0.083
    plan = make_plan(drift={'max_dcm': 0.01, 'policy': 'repeat', 'max_repeats': 1})
    rig, trials = start(plan, wind_on=lambda n, when: [0, 0, 0, 0, dty if (n == 2) else 0.0, 0])
    rig.run_to_end()
    done = rig.of(sm.TrialCompleted)
    assert [c.outcome['accepted'] for c in done] == [False, True]
    assert done[0].outcome['drift_dcm'] == pytest.approx(dcm)
    assert done[0].outcome['drift_torque_nm'] == pytest.approx(dty)
    assert 'dC_M' in rig.of(sm.AbortWindow)[0].reason
    # without max_dcm the same drift passes
    rig, _ = start(make_plan(), wind_on=lambda n, when: [0, 0, 0, 0, dty if n == 2 else 0.0, 0])
    rig.run_to_end()
    assert [c.outcome['accepted'] for c in rig.of(sm.TrialCompleted)] == [True]


def test_wind_off_trials_keep_the_fan_off_and_check_only_n_and_n_m():
    plan = make_plan(wind_speeds_mps=[0.0], drift={'max_dcm': 0.001, 'max_dcl': 0.001})
    rig, _ = start(plan, wind_on=lambda n, when: [0.001 * n, 0, 0, 0, 0.0001 * n, 0])
    holds = set()
    while not rig.m.done:
        if rig.m.state in ('RECORD', 'OFFSETS_BEFORE', 'OFFSETS_AFTER'):
            holds.add(rig.m.wind_hold_mps)
        rig.complete()
    steps = [e.step for e in rig.of(sm.Do)]
    assert [s.wind_speed_mps for s in steps if isinstance(s, st.SetWind)] == [0.0]   # the tare's, from unknown
    assert holds == {None}                               # no wind band to hold
    (c,) = rig.of(sm.TrialCompleted)
    assert c.outcome['accepted'] and 'drift_dcm' not in c.outcome
    assert 'wind off' in c.outcome['drift_coefficients']


def test_eta_is_incremental_and_equals_the_full_estimate():
    plan = load_plan(str(PLANS / 'paper-populate.yaml'))
    trials = expand(plan)[:150]
    m = sm.SweepMachine(plan, trials)
    full = st.estimate_duration_s(plan, trials)
    assert m.eta_s() == pytest.approx(full)
    rig = OffsetsRig(m)
    rig.feed(sm.Start())
    n_trials_seen = 0
    last = None
    while not m.done:
        if m.current is not None and m.step_i == 0 and m.current is not last:
            last = m.current
            n_trials_seen += 1
            # at the start of every trial: remaining = this trial + the rest, from the real rig
            k = trials.index(m.current)
            expect = st.estimate_duration_s(plan, trials[k:], m.rig)
            assert m.eta_s() == pytest.approx(expect, rel=1e-9)
        rig.complete()
    assert n_trials_seen == 150 and m.eta_s() == 0.0
    assert m._eta.builds == 1                  # built once, then O(1) per query


def test_eta_after_a_suspension_and_an_early_stop():
    plan = make_plan(tare={'when': 'new_angle', 'post_trial': False}, angles_deg=[-2, 0, 2],
                     frequencies_hz=[0.0, 2.0], early_stop=True)
    trials = expand(plan)
    m = sm.SweepMachine(plan, trials)
    rig = OffsetsRig(m)
    rig.feed(sm.Start())
    rig.run_until(lambda: m.recording)
    rig.feed(sm.Suspend(('sensor stale',)))
    rig.complete()                               # MAKE_SAFE done: SUSPENDED, tare lost
    eta = m.eta_s()
    expect = plan.settle.resume_s + st.estimate_duration_s(plan, m.queue, m.rig)
    assert eta == pytest.approx(expect)
    rig.feed(sm.Clear())
    rig.run_until(lambda: m.recording)
    rig.feed(sm.EarlyStop('half', 4.0, 2.0))      # drops the queue's middle: the chain is rebuilt
    tracker = EtaTracker(plan)
    assert tracker.remaining_s(m.queue, m._rig_after_current, 1) == pytest.approx(
        st.estimate_duration_s(plan, m.queue[1:], m._rig_after_current))
    rig.run_to_end()
    assert m.done and m.eta_s() == 0.0


def test_tare_once_keeps_one_reference_for_the_whole_run():
    plan = parse_plan({'name': 'mounting', 'wings': [False], 'wind_speeds_mps': [0.0], 'frequencies_hz': [0.0],
                       'angles_deg': [-4, 0, 4], 'gliding_window_s': 1.0, 'settle': SETTLE,
                       'tare': {'when': 'once'}})
    assert not plan.tare.post_trial
    rig, trials = start(plan)
    rig.run_until(lambda: rig.m.counts.completed == 2)

    def tares_at():                 # the pitch commanded last before each tare
        pitch, out = None, []
        for e in rig.of(sm.Do):
            if isinstance(e.step, st.SetPitch):
                pitch = e.step.pitch_rad
            elif isinstance(e.step, st.Tare):
                out.append(pitch)
        return out
    assert tares_at() == [math.radians(-4)]         # one tare, at the first angle, for all trials
    # a suspend (the DAQ may have restarted and lost its offsets) re-tares where the first tare
    # was, then moves on to the next angle: the reference stays the same
    rig.feed(sm.Suspend(('daq_node restarted',)))
    rig.complete()
    rig.feed(sm.Clear())
    rig.run_to_end()
    assert rig.m.counts.completed == 3
    assert tares_at() == [math.radians(-4), math.radians(-4)]
    pitches = [e.step.pitch_rad for e in rig.of(sm.Do) if isinstance(e.step, st.SetPitch)]
    assert pitches[-2:] == [math.radians(-4), math.radians(4)], pitches
    rec = [e.step.spec.pitch_rad for e in rig.of(sm.Do) if isinstance(e.step, st.Record)]
    assert rec == [math.radians(a) for a in (-4, 0, 4)]
    with pytest.raises(Exception) as info:
        parse_plan({'name': 'x', 'wind_speeds_mps': [0.0], 'frequencies_hz': [0.0], 'angles_deg': [0],
                    'tare': {'when': 'once', 'post_trial': True}})
    assert 'tare.post_trial' in str(info.value)


def test_coefficient_drift_of_a_yawed_sensor_is_taken_in_the_body_frame():
    from types import SimpleNamespace
    from flap_sweep.drift import to_body
    base = Rig()
    yawed = SimpleNamespace(le_offset_m=base.le_offset_m, wing_area_m2=base.wing_area_m2,
                            chord_m=base.chord_m, sensor_rpy_rad=(0.0, 0.0, math.pi))
    # a sensor turned half a turn about z sees the body's +Ty as -Ty (and +Fx as -Fx)
    assert to_body([1, 0, 0, 0, 1, 0], (0, 0, math.pi)) == pytest.approx([-1, 0, 0, 0, -1, 0], abs=1e-12)
    body_drift = [0.0, 0, 0.01, 0, 0.002, 0]
    sensor_drift = [0.0, 0, 0.01, 0, -0.002, 0]
    q = 0.5 * 1.2 * 16
    assert coefficient_drift([0] * 6, sensor_drift, 0.1, q, yawed) == \
        pytest.approx(coefficient_drift([0] * 6, body_drift, 0.1, q, base))
