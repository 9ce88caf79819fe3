"""rig_steps without DDS or rclpy, on a hand-driven clock (flap_sweep.rig_view.ManualClock):
MAKE_SAFE re-sends until a (restarted) server confirms, or fails naming the rig state; a refused
tare is retried; the window check redoes a window without its data."""
from dataclasses import fields, replace
from types import SimpleNamespace

import pytest

from flap_sweep import rig_steps as rs
from flap_sweep import steps as st
from flap_sweep.rig_view import MOTOR, TARE_OFFSETS, TUNNEL, ManualClock, RigView, TareOffsets
from flap_sweep.trials import TrialSpec
from flap_sweep.window import NS, SampleCounter, Window


class Future:
    def __init__(self):
        self.value, self.cancelled = None, False

    def done(self):
        return self.value is not None

    def result(self):
        return self.value

    def cancel(self):
        self.cancelled = True


class Server:
    """A service client whose server may be dead (calls never answer) or answer ``reply()``."""

    def __init__(self, reply=None):
        self.reply, self.calls, self.ready = reply, [], True
        self.srv_name = '/fake'

    def service_is_ready(self):
        return self.ready

    def call_async(self, request):
        f = Future()
        self.calls.append((request, f))
        if self.reply is not None:
            f.value = self.reply()
        return f


def motor(freq=0.0, mode=0, pitch=0.0):
    return SimpleNamespace(frequency_hz=freq, mode=mode, at_setpoint=True, pitch_rad=pitch,
                           pitch_setpoint_rad=pitch, frequency_setpoint_hz=0.0)


def tunnel(u=0.0, sp=0.0):
    return SimpleNamespace(wind_speed_mps=u, wind_speed_setpoint_mps=sp, at_setpoint=True)


class Requests:
    """The request messages as plain objects (the ROS ones: flap_sweep.ros.rig_steps.RosRequests)."""
    set_wind = staticmethod(lambda u: SimpleNamespace(wind_speed_mps=u))
    set_pitch = staticmethod(lambda rad: SimpleNamespace(pitch_rad=rad))
    set_wingbeat = staticmethod(lambda hz: SimpleNamespace(frequency_hz=hz))
    trigger = staticmethod(SimpleNamespace)
    rig_change = staticmethod(lambda wings, body: SimpleNamespace(wings=wings, body=body))


CFG = {f.name for f in fields(rs.StepConfig)}


def make_node(**kw):
    """A step port: a RigView on a ManualClock (``node.clock``), service clients, the config."""
    clock = ManualClock()
    cfg = rs.StepConfig(make_safe_timeout_s=30.0, make_safe_resend_s=0.05, motor_timeout_s=5.0,
                        service_timeout_s=5.0, tare_timeout_s=5.0, tare_retries=3, tare_retry_s=0.01)
    cfg = replace(cfg, **{k: kw.pop(k) for k in list(kw) if k in CFG})
    view = RigView(clock.now, clock.now_ns, counter=kw.pop('counter', SampleCounter()),
                   recorder_closed=kw.pop('recorder_closed', set()))
    view.put(MOTOR, kw.pop('motor_state', motor(4.0, 2)))
    view.put(TUNNEL, kw.pop('tunnel_state', tunnel(4.0, 4.0)))
    clients = SimpleNamespace(**{k[4:]: kw.pop(k) for k in list(kw) if k.startswith('cli_')})
    node = SimpleNamespace(view=view, cfg=cfg, clients=clients, requests=Requests, clock=clock,
                           warn=kw.pop('warn', lambda text: None), **kw)
    return node


def fresh(node):
    """The rig nodes publish their (unchanged) states now."""
    node.view.put(MOTOR, node.view.motor)
    node.view.put(TUNNEL, node.view.tunnel)


def drive(gen, node, each=lambda: None, dt=0.005, limit_s=120.0):
    """Run a step's generator to its end, moving the clock ``dt`` and calling ``each`` (the
    simulated world) before every tick; ``limit_s`` (simulated) is only a safety net."""
    for _ in range(int(limit_s / dt)):
        node.clock.advance(dt)
        each()
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value
    raise AssertionError('the step did not end')


def ok():
    return SimpleNamespace(success=True, message='')


def test_make_safe_resends_to_a_restarted_motor_until_it_confirms():
    stop, wind = Server(), Server(ok)            # the motor server is dead: calls never answer
    node = make_node(cli_stop=stop, cli_wind=wind)

    def world():
        if len(stop.calls) >= 3 and stop.reply is None:   # a new motor_node comes up after 3 sends
            stop.reply = ok
        fresh(node)
        if wind.calls:
            node.view.put(TUNNEL, tunnel(3.0, 0.0))
        if stop.reply is not None and any(f.done() for _, f in stop.calls):
            node.view.put(MOTOR, motor(0.0, 0))
    drive(rs.make_safe(node, st.MakeSafe(True, 'motor state stale')), node, world)
    # re-sent to the dead server, old calls dropped, and the restarted one's answer taken
    assert len(stop.calls) >= 4 and all(f.cancelled for _, f in stop.calls[:3])
    assert stop.calls[-1][1].done() and len(wind.calls) == 1


def test_make_safe_fails_after_its_deadline_naming_the_rig_state():
    stop = Server()
    stop.ready = False                            # no motor server at all
    node = make_node(cli_stop=stop, cli_wind=Server(ok), make_safe_timeout_s=0.3)
    with pytest.raises(rs.StepError) as err:
        drive(rs.make_safe(node, st.MakeSafe(False, 'x')), node)
    msg = str(err.value)
    assert 'the wings did not confirm the stop' in msg and 'wings 4.00 Hz' in msg and 'fan 4.00 m/s' in msg


def test_a_refused_tare_is_retried_and_a_tare_waits_for_the_rig_at_rest():
    answers = [SimpleNamespace(success=False, message='refused: only 40 of 200 settled samples'),
               SimpleNamespace(success=False, message='refused: only 120 of 200 settled samples'), ok()]
    tare = Server(lambda: answers.pop(0))
    cnt = SampleCounter()
    # the world advances one tick per step of the generator (10 ms a tick): the wings flap
    # for 20 ticks, then the rig is at rest but the DAQ stalled for 20 more
    clock = {'tick': 0}
    node = make_node(cli_tare=tare, motor_state=motor(1.0, 1), tunnel_state=tunnel(0.0, 0.0),
                     counter=cnt, motor_timeout_s=60.0, tare_timeout_s=60.0)
    assert node.view.now_ns() == 10**9

    def world():
        clock['tick'] += 1
        k = clock['tick']
        assert node.view.now_ns() == 10**9 + k * NS // 100
        fresh(node)                               # states fresh every tick
        streaming = k > 40                        # the DAQ streams at its rate only now
        cnt.add_status(node.view.now_ns(), 0, 1000.0, 1000.0 if streaming else 30.0)
        if not streaming:
            assert not tare.calls, 'tared before samples from the rig at rest arrived'
        if k > 20:
            node.view.put(MOTOR, motor(0.0, 0))   # the wings have stopped
        if tare.calls and tare.calls[-1][1].value.success:
            node.view.put(TARE_OFFSETS, TareOffsets((1.0,) * 6, 7))
    assert drive(rs.tare(node), node, world, dt=0.01) == {'offsets': [1.0] * 6, 'stamp_ns': 7}
    assert len(tare.calls) == 3 and not answers and clock['tick'] > 40
    cnt2 = SampleCounter()
    node2 = make_node(cli_tare=Server(lambda: SimpleNamespace(success=False, message='no')),
                      motor_state=motor(0.0, 0), tunnel_state=tunnel(0.0, 0.0), counter=cnt2,
                      motor_timeout_s=60.0, tare_timeout_s=60.0)

    def world2():
        fresh(node2)
        cnt2.add_status(node2.view.now_ns() + NS // 100, 0, 1000.0, 1000.0)
    with pytest.raises(rs.StepError, match='refused 3 times, last: no'):
        drive(rs.tare(node2), node2, world2)


def window_and_counter(start_s=1000, statuses=((0, 1e3), (1000, 1e3), (2000, 1e3), (3000, 1e3))):
    """A window of two wingbeats opened at ``start_s`` of host time (1000 s: room for a recorder
    100 s behind) and the DAQ's 1 Hz statuses around it, from a second before: (total, rate)."""
    spec = TrialSpec('t', 'half', True, 4.0, 4.0, 0.0, 2, 0.0)
    w = Window(spec, start_s * NS)
    for t in (0.1, 0.35, 0.6):
        w.add_wingbeat(int((start_s + t) * NS))
    cnt = SampleCounter()
    for k, (total, eff) in enumerate(statuses):
        cnt.add_status((start_s - 1 + k) * NS, total, 1000.0, eff)
    return w, cnt


def test_the_window_check_wants_samples_throughout_and_the_recorder_confirmation():
    w, cnt = window_and_counter(10, [(0, 1e3), (1000, 1e3), (1010, 10.0), (2010, 1e3)])   # stalled
    node = make_node(counter=cnt, data_timeout_s=0.1, min_sample_fraction=0.25,
                     recorder_expected=lambda: True, recorder_timeout_s=0.1, recorder_closed=set(),
                     current_sweep_id=lambda: 's')
    facts = drive(rs.verify_window(node, w), node)
    assert facts['complete'] is False and 'the DAQ stalled' in facts['incomplete']
    node.view.counter = window_and_counter(10)[1]
    facts = drive(rs.verify_window(node, w), node)
    assert facts['samples_ok'] and facts['complete'] is False and 'recorder did not confirm' in facts['incomplete']
    node.view.recorder_closed.add(('s', 't', w.end_ns))
    facts = drive(rs.verify_window(node, w), node)
    assert facts['complete'] is True and facts['recorded'] is True


def test_a_recorder_confirmation_before_the_next_status_ends_the_wait_unless_a_status_shows_a_stall():
    """The recorder checks every sample stamp of the window: once it confirms, the sweep need not
    wait for the ~1 Hz /ft/status after END; a restart or stall the statuses so far show still
    fails the window."""
    spec = TrialSpec('t', 'half', True, 4.0, 4.0, 0.0, 2, 0.0)
    w = Window(spec, 10 * NS)
    for t in (10.1, 10.35, 10.6):
        w.add_wingbeat(int(t * NS))
    cnt = SampleCounter()
    cnt.add_status(9 * NS, 0, 1000.0, 1000.0)
    cnt.add_status(10 * NS + NS // 2, 500, 1000.0, 1000.0)      # inside the window; none after END
    node = make_node(counter=cnt, data_timeout_s=10.0, recorder_expected=lambda: True,
                     recorder_timeout_s=10.0, recorder_closed={('s', 't', w.end_ns)},
                     current_sweep_id=lambda: 's')
    t0 = node.clock.now()
    facts = drive(rs.verify_window(node, w), node, dt=0.05)
    assert facts['complete'] is True and facts['samples_ok'] is True and facts['recorded'] is True
    assert node.clock.now() - t0 < 1.0                            # not the data timeout
    stalled = SampleCounter()
    stalled.add_status(9 * NS, 0, 1000.0, 1000.0)
    stalled.add_status(10 * NS + NS // 2, 10, 1000.0, 5.0)       # the DAQ stalled inside the window
    node.view.counter = stalled
    facts = drive(rs.verify_window(node, w), node, dt=0.05)
    assert facts['complete'] is False and 'the DAQ stalled' in facts['incomplete']


def test_a_confirmation_held_while_the_recorder_restarts_is_waited_for():
    """A restarted recorder's confirmation held until DDS drops its dead writer (~20 s, after the
    recorder timeout): the window waits for it, up to recorder_reidentify_s more, and completes
    when the held confirmation is believed."""
    spec = TrialSpec('t', 'half', True, 4.0, 4.0, 0.0, 2, 0.0)
    w = Window(spec, 10 * NS)
    for t in (10.1, 10.35, 10.6):
        w.add_wingbeat(int(t * NS))
    cnt = SampleCounter()
    for k in range(4):
        cnt.add_status((9 + k) * NS, 1000 * k, 1000.0, 1000.0)
    node = make_node(counter=cnt, data_timeout_s=0.1, recorder_expected=lambda: True,
                     recorder_timeout_s=10.0, recorder_reidentify_s=30.0,
                     current_sweep_id=lambda: 's')
    key = ('s', 't', w.end_ns)
    node.view.recorder_held.add(key)
    t0 = node.clock.now()

    def world():                                 # believed 22 s later
        if node.clock.now() - t0 > 22.0 and key in node.view.recorder_held:
            node.view.recorder_held.discard(key)
            node.view.recorder_closed.add(key)
    facts = drive(rs.verify_window(node, w), node, world, dt=0.05)
    assert facts['complete'] is True and node.clock.now() - t0 > 22.0
    node.view.recorder_closed.clear()
    node.view.recorder_held.add(key)                 # never believed: given up after 10 + 30 s
    t1 = node.clock.now()
    facts = drive(rs.verify_window(node, w), node, dt=0.05)
    assert facts['complete'] is False and 39.0 < node.clock.now() - t1 < 41.0


def recorder_at(node, t0, written_at):
    """The recorder's /recorder/disk status once a (steady) second, saying ``written_at(elapsed)``."""
    sent = {'n': -1}

    def world():
        elapsed = node.clock.now() - t0
        if int(elapsed) > sent['n']:
            sent['n'] = int(elapsed)
            node.view.recorder_progress.update(node.clock.now(), int(written_at(elapsed)))
    return world


def test_a_recorder_behind_end_and_catching_up_is_waited_for_not_redone():
    """20 s behind at END, writing at twice real time: past END after 10 s, confirming 2 s later.
    With a 5 s recorder timeout the trial would be redone; it completes, and the wait is said."""
    w, cnt = window_and_counter()
    warned = []
    node = make_node(counter=cnt, data_timeout_s=0.1, recorder_expected=lambda: True,
                     recorder_timeout_s=5.0, recorder_catchup_s=60.0, current_sweep_id=lambda: 's',
                     warn=warned.append)
    key, t0 = ('s', 't', w.end_ns), node.clock.now()
    behind = recorder_at(node, t0, lambda e: w.end_ns - 20 * NS + 2 * e * NS)

    def world():
        behind()
        if node.clock.now() - t0 > 12.0:
            node.view.recorder_closed.add(key)
    facts = drive(rs.verify_window(node, w), node, world, dt=0.05)
    assert facts['complete'] is True and facts['recorded'] is True
    assert node.clock.now() - t0 > 12.0
    # said once, at the 5 s timeout, when it would have been redone
    assert len(warned) == 1 and 'catching up' in warned[0] and '9.9 s before END' in warned[0]


def test_a_recorder_a_moment_behind_as_after_every_trial_is_not_warned_about():
    """Right after END the recorder's 1 Hz report is always behind END: no WARN for that."""
    w, cnt = window_and_counter()
    warned = []
    node = make_node(counter=cnt, data_timeout_s=0.1, recorder_expected=lambda: True,
                     recorder_timeout_s=5.0, current_sweep_id=lambda: 's', warn=warned.append)
    key, t0 = ('s', 't', w.end_ns), node.clock.now()
    behind = recorder_at(node, t0, lambda e: w.end_ns - NS + e * NS)

    def world():
        behind()
        if node.clock.now() - t0 > 0.5:
            node.view.recorder_closed.add(key)
    facts = drive(rs.verify_window(node, w), node, world, dt=0.05)
    assert facts['complete'] is True and not warned


def test_a_stalled_or_too_slow_recorder_still_costs_the_trial_and_says_how_far_behind():
    w, cnt = window_and_counter()
    node = make_node(counter=cnt, data_timeout_s=0.1, recorder_expected=lambda: True,
                     recorder_timeout_s=5.0, recorder_catchup_s=60.0, current_sweep_id=lambda: 's')
    t0 = node.clock.now()          # stalled 20 s behind: one status, then none advancing
    facts = drive(rs.verify_window(node, w), node, recorder_at(node, t0, lambda e: w.end_ns - 20 * NS),
                  dt=0.05)
    assert facts['complete'] is False and 'written the samples to 20.0 s before END, last advancing 5 s ago' \
        in facts['incomplete']
    assert node.clock.now() - t0 < 5.2                    # stalled at the timeout: no more time
    node.view.recorder_progress = type(node.view.recorder_progress)()
    t1 = node.clock.now()          # 100 s behind, catching up 0.5 s a second: beyond the 60 s more
    facts = drive(rs.verify_window(node, w), node,
                  recorder_at(node, t1, lambda e: w.end_ns - 100 * NS + 1.5 * e * NS), dt=0.05)
    assert facts['complete'] is False and 'behind END' in facts['incomplete']
    assert 64.9 < node.clock.now() - t1 < 65.2


def test_a_recorder_past_end_without_a_confirmation_gets_only_the_timeout():
    """A restarted recorder that never saw the START has written past END: no extra wait."""
    w, cnt = window_and_counter()
    node = make_node(counter=cnt, data_timeout_s=0.1, recorder_expected=lambda: True,
                     recorder_timeout_s=5.0, recorder_catchup_s=60.0, current_sweep_id=lambda: 's')
    t0 = node.clock.now()
    facts = drive(rs.verify_window(node, w), node,
                  recorder_at(node, t0, lambda e: w.end_ns + (1 + e) * NS), dt=0.05)
    assert facts['complete'] is False and 'behind END' not in facts['incomplete']
    assert 'past END, last advancing 0 s ago' in facts['incomplete']       # writing, not hung
    assert 4.9 < node.clock.now() - t0 < 5.2


def test_set_wind_waits_for_at_setpoint_unless_nothing_is_measured():
    """A measured wind (pitot, operator, sim) must report at_setpoint; with wind_source setpoint
    nothing is measured, so the echoed setpoint is all the sweep can wait for."""
    answer = lambda: SimpleNamespace(success=True, message='')  # noqa: E731
    measured = make_node(cli_wind=Server(answer), wind_timeout_s=0.5,
                         tunnel_state=SimpleNamespace(wind_speed_mps=3.9, wind_speed_setpoint_mps=4.0,
                                                      at_setpoint=False, wind_speed_source='pitot'))
    with pytest.raises(rs.StepError, match='the tunnel to reach 4 m/s'):
        drive(rs.set_wind(measured, 4.0), measured, lambda: fresh(measured))
    silent = make_node(cli_wind=Server(answer), wind_timeout_s=0.5,
                       tunnel_state=SimpleNamespace(wind_speed_mps=float('nan'), wind_speed_setpoint_mps=4.0,
                                                    at_setpoint=False, wind_speed_source='pitot',
                                                    fault='nothing on /tunnel/dynamic_pressure for 2 s'))
    with pytest.raises(rs.StepError, match='4 m/s: nothing on /tunnel/dynamic_pressure'):
        drive(rs.set_wind(silent, 4.0), silent, lambda: fresh(silent))     # the step says why
    unmeasured = make_node(cli_wind=Server(answer), wind_timeout_s=60.0,
                           tunnel_state=SimpleNamespace(wind_speed_mps=4.0, wind_speed_setpoint_mps=4.0,
                                                        at_setpoint=False, wind_speed_source='setpoint'))
    drive(rs.set_wind(unmeasured, 4.0), unmeasured, lambda: fresh(unmeasured))


def block_world(node, rate_hz=1000.0, block_s=0.05, latency_s=0.2, value=lambda t: 1.0,
                lost=lambda k: False):
    """A DAQ on the node's clock: a block of ``block_s`` of samples arrives ``latency_s`` after
    its last sample was taken; each axis reads ``value(t)`` at sample time t [s]; block k is
    lost on the way when ``lost(k)``."""
    state = {'next_ns': node.view.now_ns() - int(2 * NS), 'k': 0}   # streaming for 2 s
    step_ns = int(block_s * NS)

    def world():
        now = node.view.now_ns()
        while state['next_ns'] + step_ns + int(latency_s * NS) <= now:
            t0 = state['next_ns']
            n = int(round(block_s * rate_hz))
            col = [value((t0 + k * NS / rate_hz) / NS) for k in range(n)]
            if not lost(state['k']):
                for cap in list(node.view.offset_captures):
                    cap.add_block(t0, rate_hz, [col] * 6)
            state['next_ns'] = t0 + step_ns
            state['k'] += 1
    return world


def test_wind_on_offsets_average_the_samples_taken_in_their_interval_not_those_that_arrived_in_it():
    """Blocks arrive 0.2 s late: a capture by arrival would average the 0.2 s before the
    interval (the rig still settling, here reading 5) and miss its end."""
    node = make_node(data_timeout_s=2.0)
    start = node.view.now_ns() / NS
    world = block_world(node, latency_s=0.2,
                        value=lambda t: 5.0 if t < start + 0.005 else 1.0)
    out = drive(rs.wind_on_offsets(node, st.Offsets('before', 0.5)), node, world)
    assert out['offsets'] == pytest.approx([1.0] * 6)
    assert 490 <= out['n_samples'] <= 500
    assert out['stamp_ns'] == pytest.approx((start + 0.25) * NS, abs=0.01 * NS)
    assert not node.view.offset_captures


def test_wind_on_offsets_fail_naming_the_stream_when_no_sample_of_their_interval_arrives():
    node = make_node(data_timeout_s=0.3)
    with pytest.raises(rs.StepError, match='no /ft/wrench_block samples stamped in the 0.1 s'):
        drive(rs.wind_on_offsets(node, st.Offsets('after', 0.1)), node, block_world(node, latency_s=5.0))
    assert not node.view.offset_captures
    sparse = make_node(data_timeout_s=1.0, min_sample_fraction=0.5)
    three_in_four_lost = block_world(sparse, latency_s=0.05, lost=lambda k: k % 4 != 0)
    with pytest.raises(rs.StepError, match='only .* of 500 .*min_sample_fraction 0.5'):
        drive(rs.wind_on_offsets(sparse, st.Offsets('after', 0.5)), sparse, three_in_four_lost)
