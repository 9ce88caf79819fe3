"""When the recorder may close its bag after a stop signal: once the rig is at rest or silent.

``ros2 launch`` (and a Ctrl+C reaching the whole process group) signals every node at once, so
the recorder would close its bag before the actuators' ramp-down and the sweep's ABORT are in.
Instead it keeps recording until, for each source it has seen:

- the wingbeat motor (/motor/state): the latest state is at rest (frequency 0, not RAMPING or
  RUNNING), or the topic has been silent for ``silent_s``, or has no publisher and nothing came
  for ``GONE_QUIET_S`` (its node exited and what it sent is in);
- the tunnel (/tunnel/state): setpoint 0 and the measured speed below ``REST_SPEED_MPS``, or
  silent, or no publisher;
- the sweep (/sweep/status, /sweep/events): the latest status is terminal or IDLE, or no node
  publishes either topic any more (the sweep node has sent its ABORT and exited; its status is
  latched and published on change only, so silence says nothing);

bounded by ``bound_s`` from the first signal. A second signal (later than ``repeat_s`` after the
first: the terminal's SIGINT to the process group and launch's own count once) closes at once.
A recorder that never saw /motor/state nor /tunnel/state has nothing to wait for.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Optional

MOTOR, TUNNEL, SWEEP = 'motor', 'tunnel', 'sweep'
LABEL = {MOTOR: '/motor/state', TUNNEL: '/tunnel/state', SWEEP: 'the sweep'}
TIMED = (MOTOR, TUNNEL)           # sources published periodically: silence means their node is gone

SILENT_S = 2.0                    # a periodic state topic this long silent: its node has exited
# a source without a publisher counts as gone once this quiet: the messages it sent before it
# left may still be queued for us (the graph can learn of its exit before we read them all)
GONE_QUIET_S = 0.3
REPEAT_S = 0.5                    # signals closer than this to the first are one delivery
REST_SPEED_MPS = 0.2              # the fan counts as at rest below this measured speed
MOVING_MODES = (1, 2)             # WingState RAMPING, RUNNING
SWEEP_AT_REST = frozenset({'IDLE', 'DONE', 'CANCELLED', 'FAILED'})


def wings_at_rest(frequency_hz: float, mode: int) -> bool:
    """A WingState at rest: measured frequency 0 and the motor neither ramping nor running."""
    return frequency_hz == 0.0 and mode not in MOVING_MODES


def fan_at_rest(wind_speed_mps: float, wind_speed_setpoint_mps: float) -> bool:
    """A TunnelState at rest: commanded to 0 and measured below REST_SPEED_MPS (NaN is not)."""
    return wind_speed_setpoint_mps == 0.0 and abs(wind_speed_mps) < REST_SPEED_MPS


def sweep_at_rest(state: str) -> bool:
    """A SweepStatus state after which the sweep sends nothing more of a trial."""
    return state in SWEEP_AT_REST


@dataclass(frozen=True)
class Latest:
    """The latest message of one source: when it arrived (monotonic s) and what it says."""
    received_s: float
    at_rest: bool
    text: str                     # e.g. 'RUNNING at 4.00 Hz'


@dataclass(frozen=True)
class Verdict:
    close: bool
    reason: str                   # why the wait ends (close) or what it waits for


class ShutdownDrain:
    """The recorder's wait between a stop signal and closing its bag (pure: times are given)."""

    def __init__(self, bound_s: float, silent_s: float = SILENT_S, repeat_s: float = REPEAT_S) -> None:
        if not (bound_s >= 0.0 and math.isfinite(bound_s)):
            raise ValueError(f'shutdown drain bound must be a finite number of seconds >= 0, got {bound_s!r}')
        self.bound_s, self.silent_s, self.repeat_s = bound_s, silent_s, repeat_s
        self.started_s: Optional[float] = None
        self.first_signal: Optional[str] = None
        self.hurry: Optional[str] = None          # the second signal, once one came

    def signal(self, now_s: float, name: str) -> None:
        """A stop signal arrived: the first starts the wait, a later one ends it."""
        if self.started_s is None:
            self.started_s, self.first_signal = now_s, name
        elif self.hurry is None and now_s - self.started_s > self.repeat_s:
            self.hurry = name

    def start(self, now_s: float) -> None:
        """The wait starts here if no signal started it (an exception, a lifecycle shutdown)."""
        if self.started_s is None:
            self.started_s = now_s

    def verdict(self, now_s: float, latest: Mapping[str, Optional[Latest]],
                gone: Mapping[str, bool]) -> Verdict:
        """Close now, or wait on? ``latest`` per source (None: never seen), ``gone``: the
        source has no publisher left on the graph."""
        self.start(now_s)
        if latest.get(MOTOR) is None and latest.get(TUNNEL) is None:
            return Verdict(True, 'no /motor/state or /tunnel/state seen: nothing to wait for')
        settled, waiting = [], []
        for source in (MOTOR, TUNNEL, SWEEP):
            seen = latest.get(source)
            if seen is None:
                continue
            quiet = now_s - seen.received_s
            if seen.at_rest:
                settled.append(f'{LABEL[source]} at rest ({seen.text})')
            elif gone.get(source, False) and quiet > GONE_QUIET_S:
                settled.append(f'{LABEL[source]} gone (last: {seen.text}; no publisher left)')
            elif source in TIMED and quiet > self.silent_s:
                settled.append(f'{LABEL[source]} silent for {quiet:.1f} s (last: {seen.text})')
            else:
                waiting.append(f'{LABEL[source]} ({seen.text})')
        elapsed = now_s - self.started_s
        if self.hurry is not None and waiting:
            return Verdict(True, f'a second signal ({self.hurry}) after {elapsed:.1f} s: closing at '
                                 f'once, not waiting for {", ".join(waiting)}')
        if not waiting:
            return Verdict(True, f'the rig is at rest after {elapsed:.1f} s: {"; ".join(settled)}')
        if elapsed >= self.bound_s:
            return Verdict(True, f'shutdown_drain_s ({self.bound_s:g} s) reached, still waiting for '
                                 f'{", ".join(waiting)}')
        return Verdict(False, ', '.join(waiting))
