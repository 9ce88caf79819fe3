"""A fake rig for the pure state machine: completes each requested step at once (or not)."""
from __future__ import annotations

from typing import Callable, Optional

from flap_sweep import state_machine as sm
from flap_sweep import steps as st


class FakeRig:
    """Feeds events to a SweepMachine and answers its steps like an obedient rig.

    ``offsets(n)`` gives the offsets of the n-th tare (default zeros); ``journal`` (a
    flap_sweep.journal.Journal) receives the journal effects like the sweep node writes them.
    """

    def __init__(self, machine: sm.SweepMachine, offsets: Optional[Callable[[int], list]] = None,
                 journal=None) -> None:
        self.m = machine
        self.effects: list = []
        self.pending: Optional[sm.Do] = None
        self.states: list[str] = []
        self.n_tares = 0
        self.offsets = offsets or (lambda n: [0.0] * 6)
        self.journal = journal

    def feed(self, event) -> list:
        out = self.m.handle(event)
        for e in out:
            self.effects.append(e)
            if isinstance(e, sm.Do):
                self.pending = e
            self._journal(e)
        if not self.states or self.states[-1] != self.m.state:
            self.states.append(self.m.state)
        return out

    def _journal(self, e) -> None:
        j = self.journal
        if j is None:
            return
        if isinstance(e, sm.TrialStarted):
            j.trial_started(e.spec, e.attempt)
        elif isinstance(e, sm.TrialCompleted):
            j.trial_completed(e.spec, e.outcome)
        elif isinstance(e, sm.TrialAborted):
            j.trial_aborted(e.spec, e.reason, e.final)

    @property
    def step(self) -> Optional[st.Step]:
        if self.pending is None or self.m.done or self.m.step is None or self.pending.seq != self.m.seq:
            return None
        return self.pending.step

    def done_data(self, step):
        if isinstance(step, st.Tare):
            self.n_tares += 1
            return self.offsets(self.n_tares)
        if isinstance(step, st.Record):
            return {'start_ns': 1, 'end_ns': 2, 'n_complete_wingbeats': step.spec.n_wingbeats,
                    'complete': True}
        return None

    def complete(self) -> list:
        """Answer the current step as done."""
        assert self.step is not None, f'no step pending (state {self.m.state})'
        return self.feed(sm.StepDone(self.pending.seq, self.done_data(self.step)))

    def fail(self, reason: str = 'refused') -> list:
        assert self.step is not None
        return self.feed(sm.StepFailed(self.pending.seq, reason))

    def run_until(self, predicate: Callable[[], bool], limit: int = 100000) -> None:
        """Complete steps until ``predicate()`` or the sweep ends (then predicate must hold)."""
        for _ in range(limit):
            if predicate():
                return
            if self.m.done or self.step is None:
                break
            self.complete()
        assert predicate(), f'stopped in state {self.m.state} before the condition held'

    def run_to_end(self) -> None:
        self.run_until(lambda: self.m.done)

    def of(self, kind) -> list:
        return [e for e in self.effects if isinstance(e, kind)]

    def steps_of(self, kind) -> list:
        return [e.step for e in self.of(sm.Do) if isinstance(e.step, kind)]
