"""The sweep's phases and the one table of the transitions between them.

``Phase`` is a ``str`` enum: a phase compares equal to its name ('TRIAL'), so journals, tests
and /diagnostics keep their strings. ``SweepMachine`` changes phase only through ``check``,
which raises ``IllegalTransition`` for a move the table does not list.

    IDLE ----Start----> TRIAL <--------------------------------------+
    TRIAL  -> TRIAL (next trial) | PAUSED | FINAL | DONE              |
    TRIAL  -> SAFING (suspend) -> SUSPENDED -> RESUME_SETTLE ---------+
    TRIAL  -> FAILING (a step failed: make safe, next trial) ---------+
    TRIAL  -> STOPPING (cancel) -> CANCELLED
    TRIAL  -> STOPPING_FAILED (too many failures) -> FAILED
"""
from __future__ import annotations

import enum


class Phase(enum.StrEnum):
    IDLE = 'IDLE'                        # built, not started
    TRIAL = 'TRIAL'                      # running the steps of a trial (or between two)
    PAUSED = 'PAUSED'                    # held at a safe point until Resume
    FINAL = 'FINAL'                      # after the last trial: wings still, wind off
    SAFING = 'SAFING'                    # a suspender tripped: MAKE_SAFE
    SUSPENDED = 'SUSPENDED'              # safe, waiting for every suspender to clear
    RESUME_SETTLE = 'RESUME_SETTLE'      # cleared: waiting before the trial is redone
    FAILING = 'FAILING'                  # a step failed: MAKE_SAFE, then the next trial
    STOPPING = 'STOPPING'                # cancelled: MAKE_SAFE
    STOPPING_FAILED = 'STOPPING_FAILED'  # too many failures: MAKE_SAFE, then FAILED
    DONE = 'DONE'
    CANCELLED = 'CANCELLED'
    FAILED = 'FAILED'


P = Phase

# cancel and the suspenders reach these from every phase that has a trial or a step in flight
_CANCELLABLE = {P.STOPPING}
_SUSPENDABLE = {P.SAFING}

TRANSITIONS: dict[Phase, frozenset[Phase]] = {p: frozenset(to) for p, to in {
    P.IDLE: {P.TRIAL, P.CANCELLED},
    P.TRIAL: {P.TRIAL, P.PAUSED, P.FINAL, P.DONE, P.RESUME_SETTLE, P.FAILING, P.STOPPING_FAILED}
    | _SUSPENDABLE | _CANCELLABLE,
    P.PAUSED: {P.TRIAL} | _SUSPENDABLE | _CANCELLABLE,
    P.FINAL: {P.DONE, P.FAILED} | _SUSPENDABLE | _CANCELLABLE,
    P.SAFING: {P.SUSPENDED, P.RESUME_SETTLE, P.FAILED} | _CANCELLABLE,
    P.SUSPENDED: {P.RESUME_SETTLE} | _CANCELLABLE,
    P.RESUME_SETTLE: {P.TRIAL} | _SUSPENDABLE | _CANCELLABLE,
    P.FAILING: {P.TRIAL, P.FAILED} | _SUSPENDABLE | _CANCELLABLE,
    P.STOPPING: {P.CANCELLED, P.FAILED},
    P.STOPPING_FAILED: {P.FAILED},
    P.DONE: set(), P.CANCELLED: set(), P.FAILED: set(),
}.items()}

TERMINAL = frozenset({P.DONE, P.CANCELLED, P.FAILED})
# phases whose step is a MAKE_SAFE: a failure there fails the whole sweep
MAKING_SAFE = frozenset({P.SAFING, P.STOPPING, P.STOPPING_FAILED, P.FAILING})
# a Suspend here only updates the reasons: the rig is already being made safe, or is safe
HOLDS_SUSPEND = frozenset({P.IDLE, P.SAFING, P.SUSPENDED, P.STOPPING, P.STOPPING_FAILED})
# the sweep node checks the suspenders in every other phase (not before Start, not while stopping)
NO_SUSPENDERS = frozenset({P.IDLE, P.STOPPING, P.STOPPING_FAILED}) | TERMINAL

# the SweepStatus state shown in a phase; None: the name of the step being run (e.g. RECORD)
STATUS: dict[Phase, str | None] = {
    P.IDLE: 'IDLE', P.TRIAL: None, P.PAUSED: 'PAUSED', P.FINAL: None, P.SAFING: None,
    P.SUSPENDED: 'SUSPENDED', P.RESUME_SETTLE: 'RESUME_SETTLE', P.FAILING: None,
    P.STOPPING: 'STOPPING', P.STOPPING_FAILED: 'STOPPING', P.DONE: 'DONE', P.CANCELLED: 'CANCELLED',
    P.FAILED: 'FAILED',
}

# /diagnostics 'state' of each phase (flap_sweep.sweep_health)
CATEGORY: dict[Phase, str] = {
    P.IDLE: 'idle', P.DONE: 'idle', P.CANCELLED: 'idle',
    P.TRIAL: 'running', P.FINAL: 'running', P.RESUME_SETTLE: 'running',
    P.PAUSED: 'paused', P.SUSPENDED: 'paused',
    P.SAFING: 'make-safe', P.STOPPING: 'make-safe', P.STOPPING_FAILED: 'make-safe', P.FAILING: 'make-safe',
    P.FAILED: 'failed',
}


class IllegalTransition(RuntimeError):
    """The machine tried a phase change its table does not allow (a bug in the machine)."""


def check(current: Phase, new: Phase) -> Phase:
    """``new`` if the table allows ``current`` -> ``new``; else raise IllegalTransition."""
    if new not in TRANSITIONS[current]:
        allowed = ', '.join(sorted(TRANSITIONS[current])) or 'none (terminal)'
        raise IllegalTransition(f'sweep phase {current} -> {new} is not in phases.TRANSITIONS '
                                f'(from {current}: {allowed}); add it there if it is intended')
    return new


assert set(TRANSITIONS) == set(Phase) == set(STATUS) == set(CATEGORY), 'every phase needs a row'
