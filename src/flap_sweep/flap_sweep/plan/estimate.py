"""Incremental duration estimate of a running sweep: O(1) per query after an O(n) build.

The trials left are costed once along their run order (each from the rig state the one before
leaves, flap_sweep.steps), and suffix sums are kept. A query then costs the next trial from the
rig state the sweep is really in (after a suspension the rig may hold no tare, the wind may be
off) and adds the precomputed rest; while the sweep only takes trials off the front of its
queue (completed, given up, repeated in place) no rebuild is needed. When trials leave from the
middle (early stop) the chain is rebuilt once.
"""
from __future__ import annotations

from typing import Sequence

from flap_sweep import steps as st
from flap_sweep.plan.model import Plan


class EtaTracker:
    """Remaining time of ``queue[skip:]`` run from a rig state, plus the final steps [s]."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self._specs: list = []
        self._suffix: list[float] = [0.0]
        self._after: list = []
        self.builds = 0

    def _build(self, queue: Sequence, skip: int, rig: st.RigState) -> None:
        plan = self.plan
        self._specs = list(queue[skip:])
        costs, after = [], []
        for spec in self._specs:
            steps, nxt = st.trial_steps(plan, spec, rig)
            costs.append(st.steps_time_s(plan, steps, rig))
            after.append(nxt)
            rig = nxt
        suffix = [0.0] * (len(costs) + 1)
        suffix[-1] = st.steps_time_s(plan, st.final_steps(plan, rig), rig)
        for i in range(len(costs) - 1, -1, -1):
            suffix[i] = suffix[i + 1] + costs[i]
        self._suffix, self._after = suffix, after
        self.builds += 1

    def _locate(self, queue: Sequence, skip: int) -> int:
        """Index in the chain of ``queue[skip]``; -1 when the chain no longer matches the queue."""
        n_left = len(queue) - skip
        k = len(self._specs) - n_left
        if n_left <= 0 or k < 0 or self._specs[k] is not queue[skip] or self._specs[-1] is not queue[-1]:
            return -1
        return k

    def remaining_s(self, queue: Sequence, rig: st.RigState, skip: int = 0) -> float:
        """Estimated time to run ``queue[skip:]`` in order from ``rig``, final steps included."""
        plan = self.plan
        if len(queue) <= skip:
            return st.steps_time_s(plan, st.final_steps(plan, rig), rig)
        k = self._locate(queue, skip)
        if k < 0:
            self._build(queue, skip, rig)
            k = 0
        steps, after = st.trial_steps(plan, queue[skip], rig)
        total = st.steps_time_s(plan, steps, rig)
        if after == self._after[k] or k + 1 >= len(self._specs):
            if k + 1 >= len(self._specs) and after != self._after[k]:
                return total + st.steps_time_s(plan, st.final_steps(plan, after), after)
            return total + self._suffix[k + 1]
        # the rig differs from the planned chain (a suspension, a failed trial): one more trial
        # from the real state brings it back onto the chain in practice
        steps, _ = st.trial_steps(plan, self._specs[k + 1], after)
        return total + st.steps_time_s(plan, steps, after) + self._suffix[k + 2]


def survey(plan: Plan, trials: Sequence, rig: st.RigState = st.UNKNOWN) -> dict:
    """One pass over the run order: estimated duration [s] (final steps included), the time
    spent recording windows [s] and how many steps of each kind (SetWind, SetPitch,
    SetWingbeat, Tare, Offsets, SetRig, Record) the run takes."""
    counts = {'SetWind': 0, 'SetPitch': 0, 'SetWingbeat': 0, 'Tare': 0, 'Offsets': 0, 'SetRig': 0,
              'Record': 0}
    total = record = 0.0
    for spec in trials:
        steps, after = st.trial_steps(plan, spec, rig)
        for step in steps:
            total += st.step_time_s(plan, step, rig)
            rig = st.apply(rig, step, spec=spec, plan=plan)
            name = type(step).__name__
            if name in counts:
                counts[name] += 1
        record += st.record_time_s(spec)
        rig = after
    for step in st.final_steps(plan, rig):
        total += st.step_time_s(plan, step, rig)
        rig = st.apply(rig, step, plan=plan)
        counts[type(step).__name__] += 1
    return {'duration_s': total, 'record_s': record, 'steps': counts}
