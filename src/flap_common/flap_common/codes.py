"""The numeric codes of the contract messages, for the pure cores that cannot import flap_msgs.

The offline analyzer runs without a built workspace, so it cannot import the generated
``flap_msgs`` classes; these mirror their constants exactly (``TrialEvent.START``...,
``WingState.IDLE``...). test/workspace/test_codes.py checks them against ``flap_msgs``, so
they cannot drift. The trial assembler, the sweep's suspenders and the motor's mode machine
use them; nodes use the ``flap_msgs`` constants directly.
"""
from __future__ import annotations

from enum import IntEnum


class TrialEventCode(IntEnum):
    """``flap_msgs/TrialEvent.event``."""

    START = 0
    END = 1
    ABORT = 2


class WingMode(IntEnum):
    """``flap_msgs/WingState.mode``."""

    IDLE = 0
    RAMPING = 1
    RUNNING = 2
    FAULT = 3
    ESTOP = 4


class DiagnosticLevel(IntEnum):
    """``diagnostic_msgs/DiagnosticStatus.level`` (a byte there; ints in the pure health cores)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3
