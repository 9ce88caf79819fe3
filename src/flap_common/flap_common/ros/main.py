"""A node ``main`` that always reaches the node's safe state on the way out.

SIGINT, SIGTERM and SIGHUP (the terminal or SSH session the node was started from closed)
stop spinning; then ``node.safe_shutdown()`` (if the node has one) runs while the context is
still valid, so a motor node can still command its ramp to zero and a recorder can close its
bag, before the node is destroyed. A managed node that sets ``exit_requested`` (its lifecycle
shutdown transition) leaves the same way. A node with ``on_stop_signal(signum)`` hears of every
stop signal, also those arriving during its safe shutdown (the recorder: a second one closes
its bag at once).
"""
from __future__ import annotations

import signal
import sys
from typing import Callable, Optional

import rclpy
from rclpy.executors import ExternalShutdownException

from flap_common.ros.params import ParameterError


# the signals that bring a node to its safe state; SIGHUP's default would kill it without
STOP_SIGNALS = tuple(getattr(signal, name) for name in ('SIGINT', 'SIGTERM', 'SIGHUP') if hasattr(signal, name))


def run(node_factory: Callable[[], object], args: Optional[list[str]] = None,
        events_executor: bool = False, multi_threaded: bool = False) -> int:
    """Create the node, spin until SIGINT/SIGTERM/SIGHUP, run its safe shutdown, return an exit code."""
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {'requested': False, 'node': None}
    if events_executor:
        from rclpy.experimental import EventsExecutor  # not imported by `import rclpy`
        executor = EventsExecutor()
    elif multi_threaded:   # a node whose slow service must not hold up its other callbacks
        executor = rclpy.executors.MultiThreadedExecutor(num_threads=2)
    else:
        executor = rclpy.executors.SingleThreadedExecutor()

    def _on_signal(signum, _frame):
        stop['requested'] = True
        hook = getattr(stop['node'], 'on_stop_signal', None)
        if hook is not None:
            hook(signum)
        executor.wake() if hasattr(executor, 'wake') else None

    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_signal)
    node = None
    code = 0
    try:
        try:
            node = node_factory()
        except ParameterError as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 2
        stop['node'] = node
        executor.add_node(node)
        # a managed node's lifecycle shutdown asks to leave by the same safe path
        while not stop['requested'] and rclpy.ok() and not getattr(node, 'exit_requested', False):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        code = 1
        raise
    finally:
        if node is not None:
            safe = getattr(node, 'safe_shutdown', None)
            if safe is not None:
                try:
                    safe(executor)
                except Exception as exc:  # never skip the rest of the shutdown
                    print(f'error during safe shutdown: {exc}', file=sys.stderr)
                    code = code or 1
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        if rclpy.ok():
            rclpy.shutdown()
    return code
