"""How the sweep node carries out each rig step: one generator per step, polled every tick.

A step generator ``yield``s while it waits (a service response, a setpoint, a settle time)
and ``return``s the step's data when done; it raises ``StepError`` with a sentence naming what
failed. The node drops (closes) a generator whose step was overtaken, so nothing here may
leave the rig half-commanded in a way the next step does not re-command.
"""
from __future__ import annotations

import math
import time
from typing import Any, Callable, Generator, Optional

from flap_msgs.srv import SetPitch, SetWindSpeed, SetWingbeat
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_srvs.srv import Trigger

from flap_sweep import steps as st
from flap_sweep.drift import OffsetCapture
from flap_sweep.window import Window

Gen = Generator[None, None, Any]

MODE_IDLE, MODE_RUNNING, MODE_FAULT, MODE_ESTOP = 0, 2, 3, 4
PITCH_TOL_RAD = math.radians(0.05)
FREQ_TOL_HZ = 1e-6


class StepError(RuntimeError):
    """A step that cannot be completed; the message names what failed."""


def _mono() -> float:
    return time.monotonic()


def call(client, request, what: str, timeout_s: float) -> Gen:
    """Call a service, waiting (yielding) for it to appear and answer."""
    deadline = _mono() + timeout_s
    while not client.service_is_ready():
        if _mono() > deadline:
            raise StepError(f'{what}: service {client.srv_name} is not available after {timeout_s:g} s '
                            '(is its node running?)')
        yield
    future = client.call_async(request)
    while not future.done():
        if _mono() > deadline:
            future.cancel()
            raise StepError(f'{what}: no answer from {client.srv_name} within {timeout_s:g} s')
        yield
    result = future.result()
    if result is None:
        raise StepError(f'{what}: the call to {client.srv_name} failed')
    return result


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str) -> Gen:
    deadline = _mono() + timeout_s
    while not predicate():
        if _mono() > deadline:
            raise StepError(f'timed out after {timeout_s:g} s waiting for {what}')
        yield


def settle(seconds: float) -> Gen:
    deadline = _mono() + seconds
    while _mono() < deadline:
        yield


def _fresh(msg_time: float, since: float) -> bool:
    return msg_time > since


def set_wind(node, target: float) -> Gen:
    t0 = _mono()
    resp = yield from call(node.cli_wind, SetWindSpeed.Request(wind_speed_mps=float(target)),
                           f'set wind {target:g} m/s', node.service_timeout_s)
    if not resp.success:
        raise StepError(f'the tunnel refused {target:g} m/s: {resp.message}')

    def there() -> bool:
        s, t = node.tunnel_state, node.tunnel_time
        if s is None or not _fresh(t, t0) or abs(s.wind_speed_setpoint_mps - target) >= 1e-6:
            return False
        # wind_source setpoint measures nothing, so at_setpoint never comes: the plan's wind
        # settle time is all there is (flap-analyze marks those trials "wind speed not measured")
        return s.at_setpoint or getattr(s, 'wind_speed_source', '') == 'setpoint'
    yield from wait_until(there, node.wind_timeout_s, f'the tunnel to reach {target:g} m/s')


def set_pitch(node, target: float) -> Gen:
    t0 = _mono()
    resp = yield from call(node.cli_pitch, SetPitch.Request(pitch_rad=float(target)),
                           f'set pitch {math.degrees(target):+.2f} deg', node.service_timeout_s)
    if not resp.success:
        raise StepError(f'the pitch arm refused {math.degrees(target):+.2f} deg: {resp.message}')

    def there() -> bool:
        s, t = node.motor_state, node.motor_time
        return (s is not None and _fresh(t, t0) and abs(s.pitch_setpoint_rad - target) < 1e-9
                and abs(s.pitch_rad - target) < PITCH_TOL_RAD and s.at_setpoint)
    yield from wait_until(there, node.motor_timeout_s,
                          f'the pitch arm to reach {math.degrees(target):+.2f} deg')


def set_wingbeat(node, target: float) -> Gen:
    t0 = _mono()
    resp = yield from call(node.cli_wingbeat, SetWingbeat.Request(frequency_hz=float(target)),
                           f'set wingbeat {target:g} Hz', node.service_timeout_s)
    if not resp.success:
        raise StepError(f'the motor refused {target:g} Hz: {resp.message}')
    mode = MODE_IDLE if target == 0.0 else MODE_RUNNING

    def there() -> bool:
        s, t = node.motor_state, node.motor_time
        return (s is not None and _fresh(t, t0) and abs(s.frequency_setpoint_hz - target) < FREQ_TOL_HZ
                and s.at_setpoint and s.mode == mode)
    what = 'the wings to stop' if target == 0.0 else f'the wings to run at {target:g} Hz'
    yield from wait_until(there, node.motor_timeout_s, what)


def rig_at_rest_for_tare(node) -> bool:
    """Fresh states say: pitch at its setpoint, wings still, tunnel commanded to and at 0 m/s."""
    now = _mono()
    m, t = node.motor_state, node.tunnel_state
    if m is None or t is None or now - node.motor_time > 1.0 or now - node.tunnel_time > 1.0:
        return False
    return (m.mode == MODE_IDLE and m.frequency_hz == 0.0 and m.at_setpoint
            and abs(m.pitch_rad - m.pitch_setpoint_rad) < PITCH_TOL_RAD
            and t.wind_speed_setpoint_mps == 0.0 and t.at_setpoint)


def tare(node) -> Gen:
    """Ask the DAQ for a tare once the rig is at rest; a refusal (success=False, e.g. not
    enough settled samples yet) is retried ``tare_retries`` times, ``tare_retry_s`` apart."""
    last = ''
    for attempt in range(1, node.tare_retries + 1):
        yield from wait_until(lambda: rig_at_rest_for_tare(node), node.motor_timeout_s,
                              'the rig to be at rest for the tare (pitch at its setpoint, wings '
                              'still, wind 0 m/s)')
        # a stalled or lagging DAQ would tare on samples from before the rig came to rest:
        # wait for a status after this moment that reports it streaming at its rate
        rest_ns = node.now_ns()
        yield from wait_until(lambda: node.counter.streaming_since(rest_ns), node.tare_timeout_s,
                              'a /ft/status after the rig came to rest that reports the DAQ streaming')
        t0 = _mono()
        resp = yield from call(node.cli_tare, Trigger.Request(), 'tare', node.tare_timeout_s)
        if resp.success:
            deadline = _mono() + 2.0
            while node.offsets_time <= t0 and _mono() < deadline:
                yield
            if node.offsets_time <= t0:
                return None
            return {'offsets': list(node.offsets), 'stamp_ns': node.offsets_stamp_ns}
        last = resp.message
        node.get_logger().warning(f'tare attempt {attempt}/{node.tare_retries} refused: {last}; '
                                  f'retrying in {node.tare_retry_s:g} s')
        yield from settle(node.tare_retry_s)
    raise StepError(f'the tare was refused {node.tare_retries} times, last: {last}')


def wind_on_offsets(node, step: st.Offsets) -> Gen:
    """Mean tared load over ``step.seconds`` from /ft/wrench_block (wind on, wings parked)."""
    capture = OffsetCapture()
    node.offset_captures.append(capture)
    try:
        yield from settle(step.seconds)
    finally:
        node.offset_captures.remove(capture)
    if capture.n == 0:
        raise StepError(f'no {node.block_topic} samples in {step.seconds:g} s for the offsets '
                        f'{step.when} the trial (is daq_node publishing blocks?)')
    return {'offsets': capture.mean(), 'stamp_ns': capture.mid_ns(), 'n_samples': capture.n}


def set_rig(node, step: st.SetRig) -> Gen:
    what = (f'{"wings ON" if step.wings_attached else "wings OFF (body-only)"}, '
            f'body config {step.body_config!r}')
    if node.rig_mode == 'operator':
        node.request_rig_change(what)
        while not node.rig_change_confirmed():
            yield
        return None
    req = SetParameters.Request(parameters=[
        Parameter(name='sim.wings_attached', value=ParameterValue(
            type=ParameterType.PARAMETER_BOOL, bool_value=bool(step.wings_attached))),
        Parameter(name='sim.body_config', value=ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value=step.body_config)),
    ])
    resp = yield from call(node.cli_daq_params, req, f'rig change to {what}', node.service_timeout_s)
    bad = [r.reason for r in resp.results if not r.successful]
    if bad:
        raise StepError(f'the DAQ sim refused the rig change to {what}: {"; ".join(bad)}')
    return None


def record(node, spec) -> Gen:
    """Open the window now (START), close it when the wingbeats / duration are in (END), then
    check its data is whole: samples throughout, and the recorder holding START to END."""
    window = Window(spec, node.now_ns())
    node.open_window(window)
    while not window.closed(node.now_ns()):
        yield
    node.close_window(window)
    stamps = window.stamps
    tunnel = node.tunnel_state
    facts = {'start_ns': window.start_ns, 'end_ns': window.end_ns,
             'air_density_kgpm3': float(tunnel.air_density_kgpm3) if tunnel is not None else None,
             'n_complete_wingbeats': window.n_complete_wingbeats,
             'mean_period_s': ((stamps[-1] - stamps[0]) / 1e9 / (len(stamps) - 1)) if len(stamps) > 1 else None}
    facts.update((yield from verify_window(node, window)))
    return facts


def verify_window(node, window: Window) -> Gen:
    """Facts about the window's data; ``complete`` False (``incomplete`` says why) makes the
    state machine redo the trial instead of completing it."""
    start, end = window.start_ns, window.end_ns
    counter = node.counter
    deadline = _mono() + node.data_timeout_s
    while not counter.has_status_after(end) and _mono() < deadline:    # ~1 Hz statuses
        yield
    why = counter.check(start, end, node.min_sample_fraction)
    problems = [why] if why else []
    recorded = None
    if not problems and node.recorder_expected():
        deadline = _mono() + node.recorder_timeout_s
        key = (node.current_sweep_id(), window.spec.trial_id, int(end))
        while key not in node.recorder_closed and _mono() < deadline:
            yield
        recorded = key in node.recorder_closed
        if not recorded:
            problems.append(f'the recorder did not confirm within {node.recorder_timeout_s:g} s that a '
                            'closed bag segment holds the window whole (START to END with its samples)')
    return {'samples_ok': not why, 'recorded': recorded, 'complete': not problems, 'incomplete': '; '.join(problems)}


def _rig_state(node) -> str:
    """The rig as the sweep last heard it, for a MAKE_SAFE that could not be confirmed."""
    now = _mono()
    m, t = node.motor_state, node.tunnel_state
    wings = ('unknown (no /motor/state)' if m is None else
             f'{m.frequency_hz:.2f} Hz, mode {m.mode}, last /motor/state {now - node.motor_time:.1f} s ago')
    fan = ('unknown (no /tunnel/state)' if t is None else
           f'{t.wind_speed_mps:.2f} m/s (setpoint {t.wind_speed_setpoint_mps:.2f}), last /tunnel/state '
           f'{now - node.tunnel_time:.1f} s ago')
    return f'wings {wings}; fan {fan}'


class _Resender:
    """One command re-sent every ``every_s`` until an answer says success (a call to a dead
    server never answers: it is dropped and sent again, to whichever server is up now)."""

    def __init__(self, client, make_request: Callable[[], Any], every_s: float) -> None:
        self.client, self.make_request, self.every_s = client, make_request, every_s
        self.future = None
        self.sent_at = -1e9
        self.answered_at: Optional[float] = None     # monotonic time of the successful answer
        self.last_refusal = ''

    def poll(self, accept_refusal: Callable[[], bool] = lambda: False) -> None:
        if self.answered_at is not None:
            return
        if self.future is not None and self.future.done():
            resp = self.future.result()
            self.future = None
            if resp is not None and (resp.success or accept_refusal()):
                self.answered_at = _mono()
                return
            self.last_refusal = resp.message if resp is not None else 'the call failed'
        if _mono() - self.sent_at >= self.every_s:
            if self.future is not None:
                self.future.cancel()
                self.future = None
            if self.client.service_is_ready():
                self.future = self.client.call_async(self.make_request())
                self.sent_at = _mono()


def make_safe(node, step: st.MakeSafe) -> Gen:
    """Wings to zero (and the wind off), re-sent until each actuator confirms: an answer that
    says success, then a fresh state at rest (the re-sends pick up a restarted motor or tunnel
    node). Past ``make_safe_timeout_s`` the step fails, naming the rig state."""
    t0 = _mono()
    every = node.make_safe_resend_s
    wings = _Resender(node.cli_stop, Trigger.Request, every)
    wind = (_Resender(node.cli_wind, lambda: SetWindSpeed.Request(wind_speed_mps=0.0), every)
            if step.wind_off else None)

    def latched() -> bool:
        return node.motor_state is not None and node.motor_state.mode in (MODE_FAULT, MODE_ESTOP)

    def wings_still() -> bool:
        s = node.motor_state
        return (wings.answered_at is not None and s is not None and node.motor_time > wings.answered_at
                and s.frequency_hz == 0.0 and s.mode in (MODE_IDLE, MODE_FAULT, MODE_ESTOP))

    def wind_off() -> bool:
        s = node.tunnel_state
        return wind is None or (wind.answered_at is not None and s is not None
                                and node.tunnel_time > wind.answered_at
                                and s.wind_speed_setpoint_mps == 0.0)
    while True:
        wings.poll(latched)
        if wind is not None:
            wind.poll()
        if wings_still() and wind_off():
            return None
        if _mono() - t0 > node.make_safe_timeout_s:
            pending = [what for what, ok in (('the wings did not confirm the stop', wings_still()),
                                             ('the tunnel did not confirm 0 m/s', wind_off())) if not ok]
            refused = '; '.join(f'{n} refused: {r.last_refusal}' for n, r in (('motor', wings), ('tunnel', wind))
                                if r is not None and r.last_refusal)
            raise StepError(f'MAKE_SAFE not confirmed after {node.make_safe_timeout_s:g} s of re-sending: '
                            + ', '.join(pending) + (f' ({refused})' if refused else '')
                            + f'. Rig state: {_rig_state(node)}')
        yield


def run_step(node, step: st.Step) -> Gen:
    """The generator that carries out ``step``."""
    if isinstance(step, st.SetWind):
        return set_wind(node, step.wind_speed_mps)
    if isinstance(step, st.SetPitch):
        return set_pitch(node, step.pitch_rad)
    if isinstance(step, st.SetWingbeat):
        return set_wingbeat(node, step.frequency_hz)
    if isinstance(step, st.Settle):
        return settle(step.seconds)
    if isinstance(step, st.Tare):
        return tare(node)
    if isinstance(step, st.Offsets):
        return wind_on_offsets(node, step)
    if isinstance(step, st.SetRig):
        return set_rig(node, step)
    if isinstance(step, st.Record):
        return record(node, step.spec)
    if isinstance(step, st.MakeSafe):
        return make_safe(node, step)
    raise TypeError(f'no runner for step {step!r}')
