"""The sweep's health on /diagnostics: one pure function from a snapshot to a level.

The sweep node fills a ``SweepSnapshot`` (from its state machine, its lease and the operator
requests it waits for) and publishes what ``assess`` says: OK while a sweep runs as planned or
the node idles; WARN when trials are being redone, trials were given up, the sweep is held (paused,
suspended, or waiting for the operator to confirm a rig change) or the lease is at risk; ERROR
when the sweep failed, above all when MAKE_SAFE could not confirm the rig safe.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from flap_common.codes import DiagnosticLevel

from flap_sweep.phases import CATEGORY, STATUS, Phase

OK, WARN, ERROR = DiagnosticLevel.OK, DiagnosticLevel.WARN, DiagnosticLevel.ERROR

# the state machine's message when a MAKE_SAFE step failed (state_machine._on_failed)
MAKE_SAFE_FAILED = 'could not make the rig safe'

def category(phase: str) -> str:
    """idle / running / paused / make-safe / failed for a SweepMachine phase (phases.CATEGORY)."""
    try:
        return CATEGORY[Phase(phase)]
    except ValueError:
        return 'running'


@dataclass(frozen=True)
class SweepSnapshot:
    """What the node knows now; ``phase`` is the machine's (or the last sweep's, when idle)."""

    phase: str = Phase.IDLE
    running: bool = False                  # a goal is being executed
    sweep_id: str = ''
    state: str = STATUS[Phase.IDLE]        # the machine's state name (e.g. RECORD)
    trial_index: int = 0                   # 0-based, of the trial being (or next to be) run
    n_trials: int = 0
    n_done: int = 0
    attempt: int = 0                       # of the current trial (1 = first)
    n_redone: int = 0                      # extra attempts of any trial this sweep
    n_failed: int = 0                      # trials given up this sweep
    eta_s: float = 0.0
    result_message: str = ''               # the machine's (or the last sweep's) final message
    suspend_reasons: tuple[str, ...] = ()
    rig_change_pending: Optional[str] = None   # what the operator must set, then confirm
    pause_requested: bool = False
    heartbeat_gap_s: Optional[float] = None    # longest gap between lease heartbeats lately
    heartbeat_subscribers: int = 0
    fan_unconfirmed: bool = False          # a failed sweep's wind-off was not confirmed


@dataclass(frozen=True)
class SweepLimits:
    heartbeat_gap_warn_s: float = 0.5      # a lease gap this long: the executor is starved


@dataclass
class Health:
    level: int
    message: str
    values: dict = field(default_factory=dict)


def assess(s: SweepSnapshot, limits: SweepLimits = SweepLimits()) -> Health:
    """The level, a one-line message (the worst problem first) and the key/values to publish."""
    cat = category(s.phase)
    errors: list[str] = []
    warns: list[str] = []
    if s.phase == Phase.FAILED:
        if s.result_message.startswith(MAKE_SAFE_FAILED):
            errors.append('MAKE_SAFE could not confirm the rig safe: CHECK THE RIG BY HAND: ' + s.result_message)
        else:
            errors.append('sweep failed: ' + s.result_message)
    if s.fan_unconfirmed:
        errors.append('the tunnel did not confirm 0 m/s after the failure: CHECK THE FAN')
    if s.rig_change_pending:
        warns.append(f'waiting for the operator: set the rig to {s.rig_change_pending}, '
                     'then call /sweep/confirm_rig_change')
    if s.phase == Phase.PAUSED:
        warns.append('paused: waiting for /sweep/resume')
    elif s.phase == Phase.SUSPENDED or (s.suspend_reasons and cat in ('make-safe', 'paused')):
        warns.append('suspended: ' + '; '.join(s.suspend_reasons or ('(reason cleared)',)))
    if s.running and s.attempt > 1 and cat == 'running':
        warns.append(f'trial {s.trial_index + 1} is being redone (attempt {s.attempt})')
    if s.n_failed:
        warns.append(f'{s.n_failed} trial(s) given up')
    if s.running and s.heartbeat_gap_s is not None and s.heartbeat_gap_s > limits.heartbeat_gap_warn_s:
        warns.append(f'lease at risk: {s.heartbeat_gap_s:.2f} s between heartbeats '
                     f'(> {limits.heartbeat_gap_warn_s:g} s; the node is starved)')
    if s.running and s.heartbeat_subscribers == 0:
        warns.append('nobody listens to the lease heartbeat (motor_node / tunnel_node gone?)')
    if errors:
        level, message = ERROR, '; '.join(errors + warns)
    elif warns:
        level, message = WARN, '; '.join(warns)
    elif s.running:
        level, message = OK, (f'{cat}: trial {s.trial_index + 1}/{s.n_trials} ({s.state})'
                              + (', pause requested' if s.pause_requested else ''))
    else:
        level, message = OK, 'idle' + (f'; last sweep: {s.result_message}' if s.result_message else '')
    values = {
        'state': cat, 'phase': s.phase, 'step': s.state, 'sweep_id': s.sweep_id,
        'trial': f'{min(s.trial_index + 1, s.n_trials)}/{s.n_trials}' if s.n_trials else '0/0',
        'trials_done': s.n_done, 'attempt': s.attempt, 'trials_redone': s.n_redone,
        'trials_failed': s.n_failed, 'eta_s': f'{s.eta_s:.0f}',
        'lease': 'held' if s.running else 'released',
        'heartbeat_gap_s': '' if s.heartbeat_gap_s is None else f'{s.heartbeat_gap_s:.3f}',
        'heartbeat_subscribers': s.heartbeat_subscribers,
        'suspend_reasons': '; '.join(s.suspend_reasons),
        'rig_change_pending': s.rig_change_pending or '',
        'result': s.result_message,
    }
    return Health(level, message, values)


class GapMeter:
    """The longest gap between beats since the last ``take`` (steady-clock seconds, given)."""

    def __init__(self) -> None:
        self._last: Optional[float] = None
        self._max: Optional[float] = None

    def beat(self, t_s: float) -> None:
        if self._last is not None:
            gap = t_s - self._last
            self._max = gap if self._max is None else max(self._max, gap)
        self._last = t_s

    def take(self, now_s: float) -> Optional[float]:
        """The longest gap lately, counting the one still open at ``now_s``; then start over."""
        if self._last is None:
            return None
        gap = max(self._max or 0.0, now_s - self._last)
        self._max = None
        return gap

    def reset(self) -> None:
        self._last = self._max = None


def snapshot(machine, sweep_id: str, running: bool, **node_side) -> SweepSnapshot:
    """A SweepSnapshot of a SweepMachine (the current sweep's, or the last one's when idle);
    ``node_side`` adds what only the node knows (rig_change_pending, heartbeat_*, fan_unconfirmed)."""
    if machine is None:
        return SweepSnapshot(running=False, **node_side)
    m = machine
    attempt = m.attempts.get(m.current.trial_id, 0) if m.current is not None else 0
    return SweepSnapshot(
        phase=m.phase, running=running, sweep_id=sweep_id, state=m.state,
        trial_index=min(m.trial_index, max(len(m.trials) - 1, 0)), n_trials=len(m.trials),
        n_done=m.n_done, attempt=attempt, n_redone=sum(max(a - 1, 0) for a in m.attempts.values()),
        n_failed=m.counts.failed, eta_s=float(m.eta_s()),
        result_message=m.result.message if m.result is not None else '',
        suspend_reasons=tuple(m.suspend_reasons), pause_requested=m.pause_requested, **node_side)
