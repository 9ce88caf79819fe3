"""Managed (lifecycle) hardware nodes: the transitions' bookkeeping shared by daq_node,
motor_node and tunnel_node.

Each is an ``rclpy.lifecycle.LifecycleNode``: configure connects and reads the device,
activate starts streaming or allows motion, deactivate brings the device to its safe state,
cleanup disconnects, and shutdown (from any state) commands the safe state and ends the
process through the node's ``safe_shutdown``, the same path SIGINT and SIGTERM take
(``flap_common.ros.main.run``). Publishers are plain ones: /diagnostics reports the lifecycle
state ("unconfigured: not connected") and the actuators' state topics keep flowing while
inactive, so a ramp-down after deactivate is seen (docs/crash-safety.md).

A node calls ``transition(self, 'configure', self._connect)`` from ``on_configure`` (and so
on): a refusal (``ParameterError``/``TransitionRefused``, or any other exception) is logged,
kept in ``node.lifecycle_error`` for /diagnostics, and returns FAILURE, which leaves the node
in its previous state; rclpy itself would swallow the exception without a word.
"""
from __future__ import annotations

from typing import Callable

from rclpy.lifecycle import TransitionCallbackReturn

from flap_common.ros.params import ParameterError, declare

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


class TransitionRefused(RuntimeError):
    """A transition that must not happen now (e.g. cleanup while the wings still move)."""


def declare_autostart(node) -> bool:
    return declare(node, 'autostart', True, 'configure and activate at start (as `ros2 run` '
                   'always did); false: wait in unconfigured for `ros2 lifecycle set '
                   f'{node.get_fully_qualified_name()} configure` or a launch file\'s lifecycle events')


def state_label(node) -> str:
    """'unconfigured' | 'inactive' | 'active' | 'finalized' | a transition ('configuring'...)."""
    return node._state_machine.current_state[1]


def transition(node, name: str, body: Callable[[], None]) -> TransitionCallbackReturn:
    """Run ``body`` as lifecycle transition ``name``; FAILURE (logged, remembered) if it raises."""
    try:
        body()
    except Exception as exc:
        text = str(exc) if isinstance(exc, (ParameterError, TransitionRefused)) else repr(exc)
        node.lifecycle_error = f'{name} failed: {text}'
        node.get_logger().error(node.lifecycle_error)
        return FAILURE
    node.lifecycle_error = ''
    node.get_logger().info(f'lifecycle: {name} done, now {_after(name)}')
    return SUCCESS


class ManagedDevice:
    """The lifecycle callbacks of a managed hardware node, mixed into its LifecycleNode class:
    each transition runs one device step through ``transition``. The node defines
    ``_connect`` (configure), ``_activate``, ``_deactivate`` (to the safe state), ``_cleanup``
    (disconnect) and ``_leave`` (shutdown and error: the safe state, then exit)."""

    def on_configure(self, _state):
        return transition(self, 'configure', self._connect)

    def on_activate(self, _state):
        return transition(self, 'activate', self._activate)

    def on_deactivate(self, _state):
        return transition(self, 'deactivate', self._deactivate)

    def on_cleanup(self, _state):
        return transition(self, 'cleanup', self._cleanup)

    def on_shutdown(self, _state):
        return transition(self, 'shutdown', self._leave)

    def on_error(self, _state):
        self._leave()
        return SUCCESS


def _after(name: str) -> str:
    return {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
            'cleanup': 'unconfigured', 'shutdown': 'finalized'}.get(name, '?')


def autostart(node) -> None:
    """configure then activate (parameter ``autostart``, the default): a failure raises
    ParameterError after releasing what configure took, so ``run`` exits with code 2 as a
    start-up error always did."""
    if node.trigger_configure() != SUCCESS:
        raise ParameterError(node.lifecycle_error or 'configure failed')
    if node.trigger_activate() != SUCCESS:
        error = node.lifecycle_error or 'activate failed'
        node.release()
        raise ParameterError(error)


def inactive_refusal(node) -> str:
    """The answer to a motion or stream request while the node is not active."""
    name = node.get_fully_qualified_name()
    state = state_label(node)
    steps = ('configure, then activate' if state == 'unconfigured' else 'activate')
    return (f'{name} is {state}: no motion or streaming until it is active '
            f'(ros2 lifecycle set {name} {steps})')
