"""The demo's ROS side: run a sweep through the /sweep/run action in a worker thread and
hear the live analysis' /analysis/trial_result, so the terminal can show the last result.

    session = SweepSession(plan_path, sweep_id, on_feedback, on_result).start()
    while not session.done.wait(0.25): ...      # the caller keeps watching its processes
    session.result / session.error
    session.abort()                              # unblocks the worker (the node is stopped elsewhere)
"""
from __future__ import annotations

import threading
from typing import Callable, Optional

import rclpy
from rclpy.context import Context

from flap_common import topics
from flap_common.ros import qos
from flap_sweep.ros.sweep_client import run_sweep


class SweepSession:
    """One RunSweep goal followed from a background thread with its own rclpy context."""

    def __init__(self, plan_path: str, sweep_id: str, on_feedback: Callable,
                 on_result: Optional[Callable] = None, timeout_s: Optional[float] = None,
                 server_timeout_s: float = 60.0, namespace: str = '') -> None:
        self.plan_path, self.sweep_id = plan_path, sweep_id
        self.on_feedback, self.on_result = on_feedback, on_result
        self.timeout_s, self.server_timeout_s = timeout_s, server_timeout_s
        self.done = threading.Event()
        self.result = None
        self.error: Optional[BaseException] = None
        self._aborted = False
        self.context = Context()
        rclpy.init(context=self.context)
        # the rig's namespace ('' = the root): the action and the results resolve in it
        self.node = rclpy.create_node('flap_demo', namespace=namespace or None, context=self.context)
        if on_result is not None:
            from flap_msgs.msg import TrialResult
            self.node.create_subscription(TrialResult, topics.relative(topics.ANALYSIS_TRIAL_RESULT),
                                          on_result, qos.EVENTS)
        self._thread = threading.Thread(target=self._work, name='sweep-session', daemon=True)

    def start(self) -> 'SweepSession':
        self._thread.start()
        return self

    def _work(self) -> None:
        try:
            self.result = run_sweep(plan_path=self.plan_path, sweep_id=self.sweep_id,
                                    on_feedback=self.on_feedback, node=self.node,
                                    timeout_s=self.timeout_s,
                                    server_timeout_s=self.server_timeout_s)
        except BaseException as exc:    # reported by the caller, never lost in the thread
            if not self._aborted:
                self.error = exc
        finally:
            self.done.set()

    def abort(self) -> None:
        """Stop following (after the sweep node was stopped): shut the context down."""
        self._aborted = True
        if self.context.ok():
            try:
                rclpy.shutdown(context=self.context)
            except Exception:
                pass
        self._thread.join(timeout=5.0)

    def close(self) -> None:
        self.abort() if not self.done.is_set() else None
        try:
            self.node.destroy_node()
        except Exception:
            pass
        if self.context.ok():
            rclpy.shutdown(context=self.context)
