"""Start a sweep from Python (or the shell) and follow it: an action client for /sweep/run.

    from flap_sweep.ros.sweep_client import run_sweep
    result = run_sweep(plan_path='src/flap_sweep/plans/demo.yaml')   # blocks, prints progress
    print(result.success, result.message, result.journal_path)

    flap-sweep PLAN.yaml [--sweep-id ID] [--resume]      (= python -m flap_sweep.ros.sweep_client)
    flap-sweep PLAN.yaml --namespace /rig1               (or --ros-args -r __ns:=/rig1)

Ctrl+C (KeyboardInterrupt) while waiting cancels the goal (the sweep node stops the wings)
and waits for the cancel to finish before re-raising. A sweep node that vanishes (killed, or
hung: no feedback for ``silence_s``; it sends feedback every second) raises SweepServerLost
naming the journal and the command that resumes the plan; flap-sweep then exits with 3.
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time
from typing import Callable, Optional

from flap_common import topics
from flap_common.ros.namespace import add_namespace_option, parse_with_ros_args


def format_eta(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    m, s = divmod(seconds, 60)
    h, m = divmod(m, 60)
    return f'{h}:{m:02d}:{s:02d}' if h else f'{m}:{s:02d}'


def print_progress(feedback) -> None:
    """Default feedback printer: one line per state change, e.g. ``[ 3/60] RECORD ...``."""
    spec = feedback.spec
    width = len(str(feedback.n_trials))
    print(f'[{feedback.trial_index + 1:>{width}}/{feedback.n_trials}] {feedback.state:<16} '
          f'{spec.trial_id:<34} ETA {format_eta(feedback.eta_s)}', flush=True)


def print_suspension(reason: str) -> None:
    """Default suspension printer: the reason, what the sweep waits for; '' = cleared."""
    from flap_sweep.progress_display import suspension_lines
    if reason:
        print('\n'.join(suspension_lines(reason)), flush=True)
    else:
        print('suspension cleared: resuming', flush=True)


class SweepServerLost(RuntimeError):
    """The sweep node went away during the sweep; ``journal_path`` and ``resume_command`` say how
    to go on (the journal keeps every completed trial)."""

    def __init__(self, message: str, journal_path: str = '', resume_command: str = '') -> None:
        super().__init__(message)
        self.journal_path, self.resume_command = journal_path, resume_command


def _plan_name(plan_yaml: str) -> str:
    from flap_sweep.plan import PlanError, parse_plan_text
    try:
        return parse_plan_text(plan_yaml, 'plan').name
    except PlanError:
        return ''


def _journal_dir(node, executor, timeout_s: float = 5.0) -> str:
    """The sweep node's journal_dir parameter ('' if it does not answer in time)."""
    from rcl_interfaces.srv import GetParameters
    client = node.create_client(GetParameters, 'sweep_node/get_parameters')
    try:
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if not client.service_is_ready():
            return ''
        future = client.call_async(GetParameters.Request(names=['journal_dir']))
        while not future.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        values = future.result().values if future.done() and future.result() else []
        return values[0].string_value if values else ''
    finally:
        node.destroy_client(client)


class _DedupPrinter:
    def __init__(self, inner: Callable) -> None:
        self.inner, self.last = inner, None

    def __call__(self, fb) -> None:
        key = (fb.trial_index, fb.state)
        if key != self.last:
            self.last = key
            self.inner(fb)


def run_sweep(plan_path: str = '', plan_yaml: str = '', sweep_id: str = '', resume: bool = False,
              on_feedback: Optional[Callable] = print_progress, timeout_s: Optional[float] = None,
              server_timeout_s: float = 30.0, node=None, silence_s: float = 6.0,
              startup_silence_s: float = 180.0, plan_name_hint: str = '',
              ros_args: Optional[list[str]] = None,
              on_suspend: Optional[Callable[[str], None]] = print_suspension):
    """Send a RunSweep goal, follow its feedback, return the RunSweep.Result.

    The goal carries the plan's text: ``plan_yaml``, or the file ``plan_path`` read here (the
    sweep node never opens a path; PlanError if the file cannot be read).
    ``on_feedback(feedback)`` is called on every state change (None: silent). ``node``: an
    existing rclpy node to use (its context must be initialised, and nobody else may spin it);
    default: a private context and node. Raises TimeoutError if the server does not appear
    within ``server_timeout_s`` or the sweep exceeds ``timeout_s`` (the goal is then cancelled),
    RuntimeError if the goal is rejected (another sweep runs), and SweepServerLost if the
    action server disappears, or sends no feedback for ``silence_s`` once the sweep has begun
    (``startup_silence_s`` before: the node may wait for the rig first). ``plan_name_hint``:
    the plan file to name in the resume command when only ``plan_yaml`` is sent. ``ros_args``:
    the command line for the private context (e.g. ``['flap-sweep', '--ros-args', '-r',
    '__ns:=/rig1']``: the sweep_node of rig1); default: none. The action and the sweep node's
    parameter service resolve in the client node's namespace. ``on_suspend(reason)`` is called
    when /sweep/status says the sweep is suspended (or the reason changes) and with '' when it
    clears (None: silent); the default prints what the sweep waits for.
    """
    if plan_path and not plan_yaml.strip():
        from flap_sweep.plan import read_plan_text
        plan_yaml = read_plan_text(plan_path)
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from flap_msgs.action import RunSweep

    own = node is None
    context = None
    if own:
        context = Context()
        rclpy.init(args=ros_args, context=context)
        node = rclpy.create_node('sweep_client', context=context)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    client = ActionClient(node, RunSweep, topics.relative(topics.SWEEP_RUN))
    action_name = node.resolve_topic_name(topics.relative(topics.SWEEP_RUN))   # for the messages
    namespace = node.get_namespace()
    printer = _DedupPrinter(on_feedback) if on_feedback else None
    heard = {'at': 0.0}
    status_sub = None
    if on_suspend is not None:
        from flap_common.ros import qos
        from flap_msgs.msg import SweepStatus
        shown = {'reason': ''}

        def on_status(msg) -> None:
            reason = msg.suspend_reason if msg.state == 'SUSPENDED' or msg.suspend_reason else ''
            if reason != shown['reason'] and (reason or shown['reason']):
                shown['reason'] = reason
                on_suspend(reason)
        status_sub = node.create_subscription(SweepStatus, topics.relative(topics.SWEEP_STATUS),
                                              on_status, qos.LATCHED)

    def on_fb(message) -> None:
        heard['at'] = time.monotonic()
        if printer:
            printer(message.feedback)

    def spin_until(future, deadline: Optional[float]) -> bool:
        while not future.done():
            if deadline is not None and time.monotonic() > deadline:
                return False
            executor.spin_once(timeout_sec=0.1)
        return True

    try:
        deadline = time.monotonic() + server_timeout_s
        while not client.server_is_ready():
            if time.monotonic() > deadline:
                raise TimeoutError(f'no sweep_node: action {action_name} did not appear within '
                                   f'{server_timeout_s:g} s (start flap_sweep sweep_node)')
            executor.spin_once(timeout_sec=0.1)
        from flap_sweep.journal import journal_path
        sid = sweep_id or _plan_name(plan_yaml)
        jdir = _journal_dir(node, executor)
        journal = str(journal_path(jdir, sid)) if jdir and sid else '(unknown: see the sweep_node log)'
        plan_arg = shlex.quote(plan_path or plan_name_hint or 'PLAN.yaml')
        resume_cmd = (f'flap-sweep {plan_arg}' + (f' --sweep-id {shlex.quote(sweep_id)}' if sweep_id else '')
                      + (f' --namespace {namespace}' if namespace != '/' else '') + ' --resume')
        goal = RunSweep.Goal(plan_yaml=plan_yaml, sweep_id=sweep_id, resume=resume)
        send = client.send_goal_async(goal, feedback_callback=on_fb)
        if not spin_until(send, time.monotonic() + server_timeout_s):
            raise TimeoutError('the sweep node did not answer the goal')
        handle = send.result()
        if not handle.accepted:
            raise RuntimeError('the sweep node rejected the goal: a sweep is already running')
        result_future = handle.get_result_async()
        accepted_at = time.monotonic()
        gone_since = {'at': None}

        def lost() -> Optional[str]:
            now = time.monotonic()
            if client.server_is_ready():
                gone_since['at'] = None
            elif gone_since['at'] is None:
                gone_since['at'] = now
            elif now - gone_since['at'] > 3.0:
                return f'the action server {action_name} disappeared'
            if heard['at'] and now - heard['at'] > silence_s:
                return f'no feedback from the sweep node for {now - heard["at"]:.0f} s (killed or hung)'
            if not heard['at'] and now - accepted_at > startup_silence_s:
                return f'no feedback from the sweep node {startup_silence_s:g} s after the goal was accepted'
            return None

        def spin_result(deadline: Optional[float]) -> bool:
            while not result_future.done():
                if deadline is not None and time.monotonic() > deadline:
                    return False
                why = lost()
                if why:
                    raise SweepServerLost(f'{why}; the sweep did not finish. The journal keeps the completed '
                                          f'trials: {journal}. Restart sweep_node, then: {resume_cmd}',
                                          journal, resume_cmd)
                executor.spin_once(timeout_sec=0.1)
            return True
        try:
            finished = spin_result(None if timeout_s is None else time.monotonic() + timeout_s)
        except KeyboardInterrupt:
            _cancel(handle, result_future, spin_until)
            raise
        if not finished:
            _cancel(handle, result_future, spin_until)
            raise TimeoutError(f'the sweep did not finish within {timeout_s:g} s; it was cancelled')
        return result_future.result().result
    finally:
        client.destroy()
        if status_sub is not None:
            node.destroy_subscription(status_sub)
        executor.remove_node(node)
        executor.shutdown()
        if own:
            node.destroy_node()
            rclpy.shutdown(context=context)


def _cancel(handle, result_future, spin_until) -> None:
    print('cancelling the sweep (safe stop) ...', file=sys.stderr, flush=True)
    spin_until(handle.cancel_goal_async(), time.monotonic() + 10.0)
    spin_until(result_future, time.monotonic() + 60.0)


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='flap-sweep', description='run a sweep plan on a running sweep_node '
                                     '(Ctrl+C cancels it: a safe stop) and print its progress')
    parser.add_argument('plan', help='plan YAML file (sent as text)')
    parser.add_argument('--sweep-id', default='', help='default: the plan name')
    parser.add_argument('--resume', action='store_true', help='skip trials completed in the journal')
    add_namespace_option(parser)
    args, ros_args = parse_with_ros_args(parser, argv)
    from flap_sweep.plan import PlanError, read_plan_text
    try:
        text = read_plan_text(args.plan)
    except PlanError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    try:
        result = run_sweep(plan_yaml=text, sweep_id=args.sweep_id, resume=args.resume,
                           plan_name_hint=args.plan, ros_args=ros_args)
    except KeyboardInterrupt:
        return 130
    except SweepServerLost as exc:
        print(f'error: {exc}', file=sys.stderr, flush=True)
        print(f'FAILED: the sweep node vanished\njournal: {exc.journal_path}\nresume with: {exc.resume_command}',
              flush=True)
        return 3
    except (TimeoutError, RuntimeError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    print(f'{"OK" if result.success else "FAILED"}: {result.message}')
    print(f'journal: {result.journal_path}')
    return 0 if result.success else 1


if __name__ == '__main__':
    sys.exit(main())
