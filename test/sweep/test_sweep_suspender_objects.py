"""Suspenders are objects (flap_sweep.suspenders.Suspender): the state machine takes the safe
action and the resume delay from the tripped suspenders, never from the wording of a reason."""
import pickle

from flap_sweep import state_machine as sm
from flap_sweep import steps as st
from flap_sweep import suspenders as sus
from flap_sweep.plan import Suspenders
from test_sweep_state_machine import make_plan, start

OK = sus.RigSnapshot(ft_status_age_s=0.5, tunnel_age_s=0.1, motor_age_s=0.1, wind_speed_mps=4.0)
TRIPPING = {   # a snapshot field change that trips each suspender of SUSPENDERS
    'sensor stale': dict(ft_status_age_s=None), 'sensor saturated': dict(ft_saturated=True),
    'motor state stale': dict(motor_age_s=9.0), 'motor FAULT': dict(motor_mode=3),
    'motor ESTOP': dict(motor_mode=4), 'wind out of band': dict(wind_hold_mps=2.0),
    'wingbeats stopped': dict(wingbeat_gap_s=5.0, wingbeat_period_s=0.5),
    'wind not measured': dict(wind_speed_mps=float('nan'),
                              tunnel_fault='no wind measurement yet: nothing on /tunnel/dynamic_pressure'),
}


def test_each_suspender_is_an_object_whose_reason_begins_with_its_name():
    assert {s.name for s in sus.SUSPENDERS} == set(TRIPPING)
    lim = sus.Limits(Suspenders(), 3.0)
    for s in sus.SUSPENDERS:
        assert s.justification and s.check(OK, lim) is None
        (trip,) = sus.check(sus.RigSnapshot(**{**OK.__dict__, **TRIPPING[s.name]}), lim)
        assert trip.suspender is s and trip.startswith(s.name) and sus.suspender_of(str(trip)) is s
    assert [s.name for s in sus.SUSPENDERS if s.wind_off] == ['sensor saturated']
    trip = sus.restarted('daq_node')
    assert trip.suspender is sus.NODE_RESTARTED and pickle.loads(pickle.dumps(trip)).suspender == trip.suspender


def test_the_safe_action_comes_from_the_suspender_not_the_words():
    rig, _ = start(make_plan())
    rig.run_until(lambda: rig.m.state == 'RECORD')
    leak = sus.Suspender('vacuum leak', None, wind_off=True, resume_s=None, justification='test')
    out = rig.feed(sm.Suspend((leak.trip('vacuum leak: the chamber lost pressure'),)))
    assert out[-1].step == st.MakeSafe(True, 'vacuum leak: the chamber lost pressure')
    # a stale sensor whose DAQ message mentions saturation is still only a stale sensor
    rig, _ = start(make_plan())
    rig.run_until(lambda: rig.m.state == 'RECORD')
    words = 'sensor stale: the DAQ reports a fault (amplifier saturated)'
    out = rig.feed(sm.Suspend((sus.SENSOR_STALE.trip(words),)))
    assert out[-1].step == st.MakeSafe(False, words)


def test_the_resume_delay_is_the_longest_of_the_suspenders_that_tripped():
    slow = sus.Suspender('slow to recover', None, wind_off=False, resume_s=7.5, justification='test')
    rig, _ = start(make_plan())                     # the plan's settle.resume_s is 2
    rig.run_until(lambda: rig.m.state == 'RECORD')
    rig.feed(sm.Suspend((sus.SENSOR_STALE.trip('sensor stale: x'),)))
    rig.complete()
    rig.feed(sm.Suspend((sus.SENSOR_STALE.trip('sensor stale: x'), slow.trip('slow to recover: y'))))
    assert rig.m.resume_delay_s() == 7.5 and rig.m.eta_s() >= 7.5
    rig.feed(sm.Clear())
    assert rig.step == st.Settle(7.5, 'resume')
    rig.complete()
    rig.run_until(lambda: rig.m.state == 'RECORD')
    rig.feed(sm.Suspend(('sensor stale: z',)))       # a new suspension starts from the plan's delay
    rig.complete()
    rig.feed(sm.Clear())
    assert rig.step == st.Settle(2.0, 'resume')
