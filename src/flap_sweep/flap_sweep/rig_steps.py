"""How the sweep carries out each rig step: one generator per step, polled every tick.

A step generator ``yield``s while it waits (a service response, a setpoint, a settle time)
and ``return``s the step's data when done; it raises ``StepError`` with a sentence naming what
failed. The driver drops (closes) a generator whose step was overtaken, so nothing here may
leave the rig half-commanded in a way the next step does not re-command.

Pure (no rclpy): a generator sees the rig only through its port ``p`` (``StepPort``): ``p.view``
(flap_sweep.rig_view: the latest messages, their ages, the injected clocks), ``p.cfg``
(``StepConfig``: the timeouts), ``p.clients`` (service clients: ``service_is_ready``,
``call_async``, ``srv_name``), ``p.requests`` (builds the request messages) and a few calls
back into the driver (windows, the recorder, the operator). flap_sweep.ros.sweep_node builds
the ROS port; a test builds one from plain objects and a ManualClock.

A new step kind: its generator here and one line in ``RUNNERS``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Generator, Optional, Protocol

from flap_common.codes import WingMode

from flap_sweep import steps as st
from flap_sweep.drift import OffsetCapture
from flap_sweep.rig_view import MOTOR, TARE_OFFSETS, TUNNEL, RigView
from flap_sweep.window import Window, WindowRule

Gen = Generator[None, None, Any]

MODE_IDLE, MODE_RUNNING, MODE_FAULT, MODE_ESTOP = WingMode.IDLE, WingMode.RUNNING, WingMode.FAULT, WingMode.ESTOP
PITCH_TOL_RAD = math.radians(0.05)
FREQ_TOL_HZ = 1e-6


@dataclass(frozen=True)
class StepConfig:
    """The sweep node's parameters the steps use (the defaults are the node's)."""
    service_timeout_s: float = 10.0
    wind_timeout_s: float = 120.0
    motor_timeout_s: float = 60.0
    tare_timeout_s: float = 30.0
    make_safe_timeout_s: float = 60.0
    make_safe_resend_s: float = 1.0
    tare_retries: int = 5
    tare_retry_s: float = 1.0
    data_timeout_s: float = 5.0
    min_sample_fraction: float = 0.25
    recorder_timeout_s: float = 15.0
    recorder_reidentify_s: float = 30.0      # > DDS's lease on a killed recorder's writer (~20 s)
    recorder_catchup_s: float = 60.0         # more, while the recorder is behind END and writing
    rig_mode: str = 'sim'
    block_topic: str = '/ft/wrench_block'


class StepPort(Protocol):
    """What a step generator may use of the driver (flap_sweep.ros.sweep_node._Port)."""
    view: RigView
    cfg: StepConfig
    clients: Any          # .wind .pitch .wingbeat .stop .tare .daq_params
    requests: Any         # .set_wind(u) .set_pitch(rad) .set_wingbeat(hz) .trigger() .rig_change(wings, body)

    def warn(self, text: str) -> None: ...
    def open_window(self, window: Window) -> None: ...
    def close_window(self, window: Window) -> None: ...
    def recorder_expected(self) -> bool: ...
    def current_sweep_id(self) -> str: ...
    def request_rig_change(self, what: str) -> None: ...
    def rig_change_confirmed(self) -> bool: ...
    def stop_rule(self, spec) -> Optional[WindowRule]: ...   # the plan's stopping rule of a trial


class StepError(RuntimeError):
    """A step that cannot be completed; the message names what failed."""


def call(p: StepPort, client, request, what: str, timeout_s: float) -> Gen:
    """Call a service, waiting (yielding) for it to appear and answer."""
    clock = p.view.now
    deadline = clock() + timeout_s
    while not client.service_is_ready():
        if clock() > deadline:
            raise StepError(f'{what}: service {client.srv_name} is not available after {timeout_s:g} s '
                            '(is its node running?)')
        yield
    future = client.call_async(request)
    while not future.done():
        if clock() > deadline:
            future.cancel()
            raise StepError(f'{what}: no answer from {client.srv_name} within {timeout_s:g} s')
        yield
    result = future.result()
    if result is None:
        raise StepError(f'{what}: the call to {client.srv_name} failed')
    return result


def wait_until(p: StepPort, predicate: Callable[[], bool], timeout_s: float, what: str,
               why: Optional[Callable[[], str]] = None) -> Gen:
    """Yield until ``predicate``; past ``timeout_s`` a StepError naming ``what`` (and ``why()``,
    what the device itself says, when it says anything)."""
    deadline = p.view.now() + timeout_s
    while not predicate():
        if p.view.now() > deadline:
            reason = why() if why is not None else ''
            raise StepError(f'timed out after {timeout_s:g} s waiting for {what}'
                            + (f': {reason}' if reason else ''))
        yield


def settle(p: StepPort, seconds: float) -> Gen:
    deadline = p.view.now() + seconds
    while p.view.now() < deadline:
        yield


def set_wind(p: StepPort, target: float) -> Gen:
    v = p.view
    t0 = v.now()
    resp = yield from call(p, p.clients.wind, p.requests.set_wind(float(target)),
                           f'set wind {target:g} m/s', p.cfg.service_timeout_s)
    if not resp.success:
        raise StepError(f'the tunnel refused {target:g} m/s: {resp.message}')

    def there() -> bool:
        s = v.tunnel
        if s is None or not v.fresh_since(TUNNEL, t0) or abs(s.wind_speed_setpoint_mps - target) >= 1e-6:
            return False
        # wind_source setpoint measures nothing, so at_setpoint never comes: the plan's wind
        # settle time is all there is (flap-analyze marks those trials "wind speed not measured")
        return s.at_setpoint or getattr(s, 'wind_speed_source', '') == 'setpoint'
    yield from wait_until(p, there, p.cfg.wind_timeout_s, f'the tunnel to reach {target:g} m/s',
                          why=lambda: (getattr(v.tunnel, 'fault', '') if v.tunnel is not None else 'no /tunnel/state'))


def set_pitch(p: StepPort, target: float) -> Gen:
    v = p.view
    t0 = v.now()
    resp = yield from call(p, p.clients.pitch, p.requests.set_pitch(float(target)),
                           f'set pitch {math.degrees(target):+.2f} deg', p.cfg.service_timeout_s)
    if not resp.success:
        raise StepError(f'the pitch arm refused {math.degrees(target):+.2f} deg: {resp.message}')

    def there() -> bool:
        s = v.motor
        return (s is not None and v.fresh_since(MOTOR, t0) and abs(s.pitch_setpoint_rad - target) < 1e-9
                and abs(s.pitch_rad - target) < PITCH_TOL_RAD and s.at_setpoint)
    yield from wait_until(p, there, p.cfg.motor_timeout_s,
                          f'the pitch arm to reach {math.degrees(target):+.2f} deg')


def set_wingbeat(p: StepPort, target: float) -> Gen:
    v = p.view
    t0 = v.now()
    resp = yield from call(p, p.clients.wingbeat, p.requests.set_wingbeat(float(target)),
                           f'set wingbeat {target:g} Hz', p.cfg.service_timeout_s)
    if not resp.success:
        raise StepError(f'the motor refused {target:g} Hz: {resp.message}')
    mode = MODE_IDLE if target == 0.0 else MODE_RUNNING

    def there() -> bool:
        s = v.motor
        return (s is not None and v.fresh_since(MOTOR, t0) and abs(s.frequency_setpoint_hz - target) < FREQ_TOL_HZ
                and s.at_setpoint and s.mode == mode)
    what = 'the wings to stop' if target == 0.0 else f'the wings to run at {target:g} Hz'
    yield from wait_until(p, there, p.cfg.motor_timeout_s, what)


def rig_at_rest_for_tare(view: RigView) -> bool:
    """Fresh states say: pitch at its setpoint, wings still, tunnel commanded to and at 0 m/s."""
    m, t = view.motor, view.tunnel
    if m is None or t is None or view.age(MOTOR) > 1.0 or view.age(TUNNEL) > 1.0:
        return False
    return (m.mode == MODE_IDLE and m.frequency_hz == 0.0 and m.at_setpoint
            and abs(m.pitch_rad - m.pitch_setpoint_rad) < PITCH_TOL_RAD
            and t.wind_speed_setpoint_mps == 0.0 and t.at_setpoint)


def tare(p: StepPort) -> Gen:
    """Ask the DAQ for a tare once the rig is at rest; a refusal (success=False, e.g. not
    enough settled samples yet) is retried ``tare_retries`` times, ``tare_retry_s`` apart."""
    v, cfg = p.view, p.cfg
    last = ''
    for attempt in range(1, cfg.tare_retries + 1):
        yield from wait_until(p, lambda: rig_at_rest_for_tare(v), cfg.motor_timeout_s,
                              'the rig to be at rest for the tare (pitch at its setpoint, wings '
                              'still, wind 0 m/s)')
        # a stalled or lagging DAQ would tare on samples from before the rig came to rest:
        # wait for a status after this moment that reports it streaming at its rate
        rest_ns = v.now_ns()
        yield from wait_until(p, lambda: v.counter.streaming_since(rest_ns), cfg.tare_timeout_s,
                              'a /ft/status after the rig came to rest that reports the DAQ streaming')
        t0 = v.now()
        resp = yield from call(p, p.clients.tare, p.requests.trigger(), 'tare', cfg.tare_timeout_s)
        if resp.success:
            deadline = v.now() + 2.0
            while not v.fresh_since(TARE_OFFSETS, t0) and v.now() < deadline:
                yield
            if not v.fresh_since(TARE_OFFSETS, t0):
                return None
            return {'offsets': list(v.offsets.values), 'stamp_ns': v.offsets.stamp_ns}
        last = resp.message
        p.warn(f'tare attempt {attempt}/{cfg.tare_retries} refused: {last}; '
               f'retrying in {cfg.tare_retry_s:g} s')
        yield from settle(p, cfg.tare_retry_s)
    raise StepError(f'the tare was refused {cfg.tare_retries} times, last: {last}')


def wind_on_offsets(p: StepPort, step: st.Offsets) -> Gen:
    """Mean tared load of the samples stamped in the next ``step.seconds`` (wind on, wings
    parked), from /ft/wrench_block; waits up to ``data_timeout_s`` after the interval for its
    last samples to arrive."""
    v, cfg = p.view, p.cfg
    start = v.now_ns()
    capture = OffsetCapture(start, start + max(1, int(round(step.seconds * 1e9))))
    v.offset_captures.append(capture)
    try:
        yield from settle(p, step.seconds)
        deadline = v.now() + cfg.data_timeout_s
        while not capture.complete and v.now() < deadline:
            yield
    finally:
        v.offset_captures.remove(capture)
    where = f'for the offsets {step.when} the trial'
    if capture.n == 0 or not capture.complete:
        raise StepError(f'no {cfg.block_topic} samples stamped in the {step.seconds:g} s {where} '
                        f'arrived within {cfg.data_timeout_s:g} s after it (is daq_node '
                        'publishing blocks? is its clock mapping far off the host clock?)')
    if capture.n < cfg.min_sample_fraction * capture.expected():
        raise StepError(f'only {capture.n} of {capture.expected():.0f} {cfg.block_topic} samples '
                        f'{where} (below min_sample_fraction {cfg.min_sample_fraction:g}): the '
                        'stream has gaps; see /ft/status')
    return {'offsets': capture.mean(), 'stamp_ns': capture.mid_ns(), 'n_samples': capture.n}


def set_rig(p: StepPort, step: st.SetRig) -> Gen:
    what = (f'{"wings ON" if step.wings_attached else "wings OFF (body-only)"}, '
            f'body config {step.body_config!r}')
    if p.cfg.rig_mode == 'operator':
        p.request_rig_change(what)
        while not p.rig_change_confirmed():
            yield
        return None
    req = p.requests.rig_change(bool(step.wings_attached), step.body_config)
    resp = yield from call(p, p.clients.daq_params, req, f'rig change to {what}', p.cfg.service_timeout_s)
    bad = [r.reason for r in resp.results if not r.successful]
    if bad:
        raise StepError(f'the DAQ sim refused the rig change to {what}: {"; ".join(bad)}')
    return None


def record(p: StepPort, spec) -> Gen:
    """Open the window now (START), close it when the wingbeats / duration are in (END), then
    check its data is whole: samples throughout, and the recorder holding START to END.

    With a stopping rule (``p.stop_rule``) the window closes after the wingbeat at which the
    live analysis says the answer is known (/analysis/window_stop for this trial, n >=
    min_wingbeats), at the rule's max_wingbeats at the latest; END and the facts say why."""
    v = p.view
    rule = p.stop_rule(spec)
    key = (p.current_sweep_id(), spec.trial_id)
    v.window_stops.pop(key, None)          # a stop left from an earlier attempt of this trial
    window = Window(spec, v.now_ns(), rule)
    p.open_window(window)
    while not window.closed(v.now_ns()):
        stop = v.window_stops.pop(key, None) if rule is not None else None
        if stop is not None:
            refused = window.stop_at(stop.stamp_ns, stop.n_wingbeats, stop.describe())
            if refused and window.end_ns is None:
                p.warn(f'trial {spec.trial_id}: /analysis/window_stop ignored ({refused}); the '
                       'window goes on to its count')
        yield
    p.close_window(window)
    stamps = window.stamps
    tunnel = v.tunnel
    facts = {'start_ns': window.start_ns, 'end_ns': window.end_ns,
             'air_density_kgpm3': float(tunnel.air_density_kgpm3) if tunnel is not None else None,
             'n_complete_wingbeats': window.n_complete_wingbeats,
             'end_reason': window.end_reason or ('duration' if spec.gliding else 'count'),
             'mean_period_s': ((stamps[-1] - stamps[0]) / 1e9 / (len(stamps) - 1)) if len(stamps) > 1 else None}
    facts.update((yield from verify_window(p, window)))
    return facts


def verify_window(p: StepPort, window: Window) -> Gen:
    """Facts about the window's data; ``complete`` False (``incomplete`` says why) makes the
    state machine redo the trial instead of completing it."""
    v, cfg = p.view, p.cfg
    start, end = window.start_ns, window.end_ns
    counter = v.counter
    expected = p.recorder_expected()
    key = (p.current_sweep_id(), window.spec.trial_id, int(end))
    deadline = v.now() + cfg.data_timeout_s
    # ~1 Hz statuses: a recorder that confirms the window first has checked every sample stamp
    # of it in the bag, which the status after END would only count (half a second per trial)
    while not counter.has_status_after(end) and not (expected and key in v.recorder_closed) \
            and v.now() < deadline:
        yield
    why = counter.check(start, end, cfg.min_sample_fraction,
                        need_after=not (expected and key in v.recorder_closed))
    problems = [why] if why else []
    recorded = None
    if not problems and expected:
        t0 = v.now()
        deadline = t0 + cfg.recorder_timeout_s
        # a confirmation held while a restarted recorder is identified again waits for that
        held_deadline = deadline + cfg.recorder_reidentify_s
        # a recorder still behind END at the timeout but writing will confirm: the timeout is
        # renewed while it writes, up to recorder_catchup_s more
        cap = deadline + cfg.recorder_catchup_s
        progress, waited_for = v.recorder_progress, 0.0
        while key not in v.recorder_closed:
            now = v.now()
            if (waited_for or deadline <= now) and now < cap and progress.catching_up(now, end):
                if not waited_for:
                    p.warn(f'trial {window.spec.trial_id}: the recorder has written the samples only up '
                           f'to {progress.behind_s(end):.1f} s before END and is catching up: waiting '
                           f'for it (up to {cfg.recorder_catchup_s:g} s more) instead of redoing the trial')
                waited_for = max(waited_for, progress.behind_s(end))
                deadline = max(deadline, min(cap, now + cfg.recorder_timeout_s))
            if not (now < deadline or (key in v.recorder_held and now < held_deadline)):
                break
            yield
        recorded = key in v.recorder_closed
        if not recorded:
            problems.append(f'the recorder did not confirm within {v.now() - t0:.0f} s that a '
                            'closed bag segment holds the window whole (START to END with its samples)'
                            + (f'; it was up to {waited_for:.1f} s behind END' if waited_for else '')
                            + progress.describe(v.now(), end))
    return {'samples_ok': not why, 'recorded': recorded, 'complete': not problems, 'incomplete': '; '.join(problems)}


def rig_state_text(view: RigView) -> str:
    """The rig as the sweep last heard it, for a MAKE_SAFE that could not be confirmed."""
    m, t = view.motor, view.tunnel
    wings = ('unknown (no /motor/state)' if m is None else
             f'{m.frequency_hz:.2f} Hz, mode {m.mode}, last /motor/state {view.age(MOTOR):.1f} s ago')
    fan = ('unknown (no /tunnel/state)' if t is None else
           f'{t.wind_speed_mps:.2f} m/s (setpoint {t.wind_speed_setpoint_mps:.2f}), last /tunnel/state '
           f'{view.age(TUNNEL):.1f} s ago')
    return f'wings {wings}; fan {fan}'


class _Resender:
    """One command re-sent every ``every_s`` until an answer says success (a call to a dead
    server never answers: it is dropped and sent again, to whichever server is up now)."""

    def __init__(self, clock: Callable[[], float], client, make_request: Callable[[], Any],
                 every_s: float) -> None:
        self.clock, self.client, self.make_request, self.every_s = clock, client, make_request, every_s
        self.future = None
        self.sent_at = -1e9
        self.answered_at: Optional[float] = None     # steady-clock time of the successful answer
        self.last_refusal = ''

    def poll(self, accept_refusal: Callable[[], bool] = lambda: False) -> None:
        if self.answered_at is not None:
            return
        if self.future is not None and self.future.done():
            resp = self.future.result()
            self.future = None
            if resp is not None and (resp.success or accept_refusal()):
                self.answered_at = self.clock()
                return
            self.last_refusal = resp.message if resp is not None else 'the call failed'
        if self.clock() - self.sent_at >= self.every_s:
            if self.future is not None:
                self.future.cancel()
                self.future = None
            if self.client.service_is_ready():
                self.future = self.client.call_async(self.make_request())
                self.sent_at = self.clock()


def make_safe(p: StepPort, step: st.MakeSafe) -> Gen:
    """Wings to zero (and the wind off), re-sent until each actuator confirms: an answer that
    says success, then a fresh state at rest (the re-sends pick up a restarted motor or tunnel
    node). Past ``make_safe_timeout_s`` the step fails, naming the rig state."""
    v, cfg = p.view, p.cfg
    t0 = v.now()
    every = cfg.make_safe_resend_s
    wings = _Resender(v.now, p.clients.stop, p.requests.trigger, every)
    wind = (_Resender(v.now, p.clients.wind, lambda: p.requests.set_wind(0.0), every)
            if step.wind_off else None)

    def latched() -> bool:
        return v.motor is not None and v.motor.mode in (MODE_FAULT, MODE_ESTOP)

    def wings_still() -> bool:
        s = v.motor
        return (wings.answered_at is not None and s is not None and v.fresh_since(MOTOR, wings.answered_at)
                and s.frequency_hz == 0.0 and s.mode in (MODE_IDLE, MODE_FAULT, MODE_ESTOP))

    def wind_off() -> bool:
        s = v.tunnel
        return wind is None or (wind.answered_at is not None and s is not None
                                and v.fresh_since(TUNNEL, wind.answered_at)
                                and s.wind_speed_setpoint_mps == 0.0)
    while True:
        wings.poll(latched)
        if wind is not None:
            wind.poll()
        if wings_still() and wind_off():
            return None
        if v.now() - t0 > cfg.make_safe_timeout_s:
            pending = [what for what, ok in (('the wings did not confirm the stop', wings_still()),
                                             ('the tunnel did not confirm 0 m/s', wind_off())) if not ok]
            refused = '; '.join(f'{n} refused: {r.last_refusal}' for n, r in (('motor', wings), ('tunnel', wind))
                                if r is not None and r.last_refusal)
            raise StepError(f'MAKE_SAFE not confirmed after {cfg.make_safe_timeout_s:g} s of re-sending: '
                            + ', '.join(pending) + (f' ({refused})' if refused else '')
                            + f'. Rig state: {rig_state_text(v)}')
        yield


# one runner per step kind (steps.STEP_KINDS): a new step kind adds its line here
RUNNERS: dict[type, Callable[[StepPort, Any], Gen]] = {
    st.SetWind: lambda p, s: set_wind(p, s.wind_speed_mps),
    st.SetPitch: lambda p, s: set_pitch(p, s.pitch_rad),
    st.SetWingbeat: lambda p, s: set_wingbeat(p, s.frequency_hz),
    st.Settle: lambda p, s: settle(p, s.seconds),
    st.Tare: lambda p, s: tare(p),
    st.Offsets: wind_on_offsets,
    st.SetRig: set_rig,
    st.Record: lambda p, s: record(p, s.spec),
    st.MakeSafe: make_safe,
}


def run_step(p: StepPort, step: st.Step) -> Gen:
    """The generator that carries out ``step``."""
    runner = RUNNERS.get(type(step))
    if runner is None:
        raise TypeError(f'no runner for step {step!r} (add it to rig_steps.RUNNERS)')
    return runner(p, step)


assert set(RUNNERS) == set(st.STEP_KINDS), 'every step kind needs a runner'
