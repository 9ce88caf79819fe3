"""The rig view (flap_sweep.rig_view): latest messages and their ages on an injected clock, and
the suspenders judging its snapshot as time passes, with neither rclpy nor sleeps."""
from types import SimpleNamespace

from flap_sweep import suspenders as sus
from flap_sweep.plan import Suspenders
from flap_sweep.rig_view import FT_STATUS, MOTOR, TUNNEL, WINGBEAT, ManualClock, RigView

LIM = sus.Limits(Suspenders(wind_band_mps=0.3, sensor_stale_s=3.0), state_stale_s=2.0)


def rig():
    clock = ManualClock()
    view = RigView(clock.now, clock.now_ns)
    return clock, view


def publish(view, u=4.0):
    view.put(FT_STATUS, SimpleNamespace(ok=True, saturated=False, message=''))
    view.put(MOTOR, SimpleNamespace(mode=2, fault=''))
    view.put(TUNNEL, SimpleNamespace(wind_speed_mps=u))


def names(view, **kw):
    return [t.suspender.name for t in sus.check(view.snapshot(**kw), LIM)]


def test_ages_follow_the_injected_clock():
    clock, view = rig()
    assert view.age(MOTOR) is None and view.received_at(MOTOR) == 0.0 and view.motor is None
    view.put(MOTOR, 'm1')
    clock.advance(1.5)
    assert abs(view.age(MOTOR) - 1.5) < 1e-9 and view.motor == 'm1'
    t = view.now()
    assert not view.fresh_since(MOTOR, t)
    clock.advance(0.1)
    view.put(MOTOR, 'm2')
    assert view.fresh_since(MOTOR, t) and view.age(MOTOR) == 0.0 and view.motor == 'm2'
    assert view.now_ns() == 1_000_000_000 + 1_600_000_000


def test_nothing_heard_trips_the_staleness_suspenders_then_publishing_clears_them():
    clock, view = rig()
    assert names(view) == ['sensor stale', 'motor state stale']
    publish(view)
    assert names(view, wind_hold_mps=4.1) == []
    clock.advance(2.5)                      # motor and tunnel state now older than state_stale_s
    assert names(view, wind_hold_mps=4.0) == ['motor state stale', 'wind out of band']
    clock.advance(1.0)                      # and /ft/status older than sensor_stale_s
    assert names(view) == ['sensor stale', 'motor state stale']
    publish(view, u=3.0)
    assert names(view, wind_hold_mps=4.0) == ['wind out of band']


def test_the_wingbeat_gap_counts_from_the_window_opening_or_the_last_wingbeat():
    clock, view = rig()
    publish(view)
    view.put(WINGBEAT, 'before the window')
    clock.advance(5.0)
    publish(view)
    opened = view.now()
    clock.advance(1.2)
    assert abs(view.snapshot(wingbeat_period_s=0.25, window_opened_s=opened).wingbeat_gap_s - 1.2) < 1e-9
    assert names(view, wingbeat_period_s=0.25, window_opened_s=opened) == ['wingbeats stopped']
    view.put(WINGBEAT, 'in the window')
    clock.advance(0.5)
    assert names(view, wingbeat_period_s=0.25, window_opened_s=opened) == []
    assert view.snapshot().wingbeat_gap_s is None        # no flapping window: no check
