"""The sweep as a pure, event-driven state machine (no ROS, no clocks, no waiting).

``SweepMachine.handle(event)`` returns a list of effects. One of them at a time is a ``Do``:
a rig step (flap_sweep.steps) the driver carries out and answers with ``StepDone(seq, data)``
or ``StepFailed(seq, reason)``; answers with an old ``seq`` are ignored, so a step that was
overtaken by a suspender or a cancel can never move the sweep on. The other effects are for
the journal and the event stream (``TrialStarted``, ``TrialCompleted``, ``TrialAborted``,
``TrialSkipped``, ``AbortWindow``) and the end (``Finished``).

Phases (flap_sweep.phases: the Enum and its one transition table, checked in ``_enter``):
IDLE -> TRIAL (the steps of each trial) -> FINAL (wings still, wind off) -> DONE.
Pause: at the next safe point (between trials) -> PAUSED until Resume. Suspend (the reasons
are flap_sweep.suspenders Trips: sensor stale, saturated, wind out of band, motor fault, ...):
abort the trial, MAKE_SAFE (the tunnel too if a tripped suspender's safe action says so) ->
SUSPENDED until Clear, then RESUME_SETTLE (the longest resume delay of the suspenders that
tripped) and the interrupted trial is redone from the start. Cancel: abort the trial,
MAKE_SAFE (STOPPING) -> CANCELLED. What each done step changes in the record of the rig is
``steps.apply``, the same rule the step list and the ETA use. A failed step aborts the trial and
makes the rig safe; the trial is then redone from its start (``MAX_STEP_REDOS`` times: a tare
refused while a wing still rang, a drive that timed out once), after that it fails and the sweep
goes on. ``MAX_CONSECUTIVE_FAILURES`` failed attempts in a row, or a failed MAKE_SAFE, end the
sweep as FAILED.
A trial whose Record data says ``complete: False`` (samples missing in the window, or the
recorder did not confirm it holds the window whole) is never completed: it is redone
(``MAX_DATA_REDOS`` times at most). After a MAKE_SAFE the pitch and wind are re-commanded
and the next trial re-tares: a node may have restarted with its state lost.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Optional, Sequence

from flap_sweep import drift as drift_check
from flap_sweep import phases
from flap_sweep import steps as st
from flap_sweep.drift import drift_of, offsets_of  # noqa: F401  (drift_of: public here since before)
from flap_sweep.plan import Plan
from flap_sweep.plan.estimate import EtaTracker
from flap_sweep.phases import IllegalTransition, Phase  # noqa: F401  (public here)
from flap_sweep.spec import TrialSpec
from flap_sweep.suspenders import Suspender, suspender_of

MAX_CONSECUTIVE_FAILURES = 3
MAX_DATA_REDOS = 3                 # a trial whose data is not whole is redone this often, then failed
MAX_STEP_REDOS = 1                 # a trial whose step failed is redone this often, then failed
EARLY_STOP_WIND_TOL_MPS = 0.25     # /analysis/stability's U may be a measured mean
EARLY_STOP_FREQ_TOL_HZ = 1e-3


# ------------------------------------------------------------------ events (driver -> machine)
@dataclass(frozen=True)
class Start:
    pass


@dataclass(frozen=True)
class StepDone:
    seq: int
    data: Any = None         # Tare: 6 offsets or None; Record: window facts (dict)


@dataclass(frozen=True)
class StepFailed:
    seq: int
    reason: str


@dataclass(frozen=True)
class Pause:
    pass


@dataclass(frozen=True)
class Resume:
    pass


@dataclass(frozen=True)
class Cancel:
    pass


@dataclass(frozen=True)
class Suspend:
    reasons: tuple[str, ...]     # every suspender now tripped: suspenders.Trip (or plain sentences)


@dataclass(frozen=True)
class Clear:
    pass


@dataclass(frozen=True)
class EarlyStop:
    """The slope of this wings-on set is known well enough: skip its remaining angles."""
    body_config: str
    wind_speed_mps: float
    frequency_hz: float


# ----------------------------------------------------------------- effects (machine -> driver)
@dataclass(frozen=True)
class Do:
    seq: int
    step: st.Step


@dataclass(frozen=True)
class TrialStarted:
    spec: TrialSpec
    attempt: int


@dataclass(frozen=True)
class TrialCompleted:
    spec: TrialSpec
    outcome: dict            # 'accepted' False: the trial will be repeated (drift)


@dataclass(frozen=True)
class TrialAborted:
    spec: TrialSpec
    reason: str
    final: bool              # True: given up (counted as failed); False: it will be redone


@dataclass(frozen=True)
class TrialSkipped:
    spec: TrialSpec
    reason: str


@dataclass(frozen=True)
class AbortWindow:
    """Tell the analysis to drop this trial's window (ABORT event), open or already closed."""
    spec: TrialSpec
    reason: str


@dataclass(frozen=True)
class Finished:
    success: bool
    message: str


TERMINAL = phases.TERMINAL


@dataclass
class Counts:
    completed: int = 0       # accepted this run
    failed: int = 0          # given up this run
    skipped: int = 0         # already completed in the journal
    early_stopped: int = 0   # skipped because the slope was already known
    marked: int = 0          # accepted with a drift mark
    repeats: int = 0         # drift repeats


class SweepMachine:
    """Sequences the trials of a plan; see the module docstring for the phases."""

    def __init__(self, plan: Plan, trials: Sequence[TrialSpec],
                 completed_ids: Iterable[str] = ()) -> None:
        self.plan = plan
        self.trials = list(trials)
        done = set(completed_ids)
        self._index = {t.trial_id: i for i, t in enumerate(self.trials)}
        self.queue: list[TrialSpec] = [t for t in self.trials if t.trial_id not in done]
        self.counts = Counts(skipped=len(self.trials) - len(self.queue))
        self.completed_specs: list[TrialSpec] = [t for t in self.trials if t.trial_id in done]
        self._phase = Phase.IDLE
        self._step_state = ''          # the SweepStatus name of the step issued last
        self.rig = st.UNKNOWN
        self.current: Optional[TrialSpec] = None   # the trial being run (started, not ended)
        self.steps: list[st.Step] = []
        self.step_i = 0
        self.seq = 0
        self.attempts: dict[str, int] = {}
        self.trips: dict[str, int] = {}
        self.drift_repeats: dict[str, int] = {}
        self.data_redos: dict[str, int] = {}
        self.step_redos: dict[str, int] = {}
        self.pause_requested = False
        self.suspend_reasons: tuple[str, ...] = ()
        self._tripped: dict[str, Suspender] = {}   # every suspender tripped since the suspension began
        self._cleared_while_safing = False
        self._consecutive_failures = 0
        self._failure_message = ''
        self._last_offsets: Optional[list[float]] = None
        self._ref_offsets: Optional[list[float]] = None
        self._last_offsets_ns: Optional[int] = None
        self._ref_offsets_ns: Optional[int] = None
        self._wind_on: dict[str, tuple] = {}       # Offsets 'before' / 'after': (offsets, stamp_ns)
        self._record: Optional[dict] = None
        self._rig_after_current = st.UNKNOWN
        self.result: Optional[Finished] = None
        self._eta = EtaTracker(plan)

    # ------------------------------------------------------------------ read-only views
    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def state(self) -> str:
        """The SweepStatus state: the phase's own name (PAUSED, ...) or the step's (RECORD, ...)."""
        return phases.STATUS[self._phase] or self._step_state

    @property
    def step(self) -> Optional[st.Step]:
        return self.steps[self.step_i] if self.step_i < len(self.steps) else None

    @property
    def recording(self) -> bool:
        return self.phase == Phase.TRIAL and isinstance(self.step, st.Record)

    @property
    def done(self) -> bool:
        return self.phase in TERMINAL

    @property
    def trial_index(self) -> int:
        """0-based index in the plan's order of the trial being (or next to be) run."""
        spec = self.current or (self.queue[0] if self.queue else None)
        return self._index[spec.trial_id] if spec else len(self.trials)

    @property
    def n_done(self) -> int:
        """Trials finished for this plan: completed now or before (journal), failed, skipped."""
        c = self.counts
        return c.completed + c.skipped + c.failed + c.early_stopped

    @property
    def wind_hold_mps(self) -> Optional[float]:
        """The wind the trial holds now (for the wind-band suspender), or None when not held."""
        if self.phase != Phase.TRIAL or self.current is None or isinstance(self.step, (st.SetWind, st.MakeSafe)):
            return None
        if self.current.wind_off and self.rig.wind_speed_mps == 0.0:
            return None        # U = 0: the fan is off, there is no wind to hold
        return self.rig.wind_speed_mps

    def eta_s(self) -> float:
        """Estimated time to the end of the sweep [s]; O(1) per call (plan.estimate.EtaTracker)."""
        if self.done:
            return 0.0
        rig = self.rig
        total = 0.0
        skip = 0
        if self.current is not None and self.phase == Phase.TRIAL:
            total += st.steps_time_s(self.plan, self.steps[self.step_i:], rig)
            rig, skip = self._rig_after_current, 1
        elif self.phase == Phase.SUSPENDED:
            total += self.resume_delay_s()
        elif self.phase == Phase.RESUME_SETTLE and self.step is not None:
            total += self.step.seconds
        return total + self._eta.remaining_s(self.queue, rig, skip)

    # ------------------------------------------------------------------ the one entry point
    def handle(self, event: object) -> list:
        """Feed one event; return the effects to carry out, in order."""
        if self.done:
            return []
        out: list = []
        if isinstance(event, Start):
            if self.phase == Phase.IDLE:
                self._enter(Phase.TRIAL)
                self._next_trial(out)
        elif isinstance(event, StepDone):
            if event.seq == self.seq and self.step is not None:
                self._on_done(event.data, out)
        elif isinstance(event, StepFailed):
            if event.seq == self.seq and self.step is not None:
                self._on_failed(event.reason, out)
        elif isinstance(event, Pause):
            if self.phase != Phase.IDLE:
                self.pause_requested = True
        elif isinstance(event, Resume):
            self.pause_requested = False
            if self.phase == Phase.PAUSED:
                self._enter(Phase.TRIAL)
                self._next_trial(out)
        elif isinstance(event, Cancel):
            self._cancel(out)
        elif isinstance(event, Suspend):
            self._suspend(tuple(event.reasons), out)
        elif isinstance(event, Clear):
            self._clear(out)
        elif isinstance(event, EarlyStop):
            self._early_stop(event, out)
        else:
            raise TypeError(f'SweepMachine cannot handle {event!r}')
        return out

    # ------------------------------------------------------------------ internals
    def _enter(self, phase: Phase) -> None:
        """The one place the phase changes: phases.TRANSITIONS must allow it."""
        self._phase = phases.check(self._phase, phase)

    def _issue(self, out: list) -> None:
        """Emit the current step (with a fresh seq) and name the state after it."""
        self.seq += 1
        step = self.step
        assert step is not None
        self._step_state = step.state
        out.append(Do(self.seq, step))

    def _run(self, steps: list[st.Step], out: list) -> None:
        self.steps, self.step_i = list(steps), 0
        self._issue(out)

    def _next_trial(self, out: list) -> None:
        """The safe point between trials: pause, start the next trial, or finish."""
        self.current = None
        if self.pause_requested:
            self._enter(Phase.PAUSED)
            self.steps, self.step_i = [], 0
            return
        if not self.queue:
            final = st.final_steps(self.plan, self.rig)
            if final:
                self._enter(Phase.FINAL)
                self._run(final, out)
            else:
                self._finish(out)
            return
        spec = self.queue[0]
        self.current = spec
        self.attempts[spec.trial_id] = self.attempts.get(spec.trial_id, 0) + 1
        self._record = None
        self._ref_offsets = self._ref_offsets_ns = None
        shared = self.plan.tare.share_offsets and self.rig.offsets_key == st.offsets_key(spec)
        # tare.share_offsets: the last trial's after-offsets, taken where this one starts, are its before
        self._wind_on = {'before': self._wind_on['after']} if shared and 'after' in self._wind_on else {}
        steps, self._rig_after_current = st.trial_steps(self.plan, spec, self.rig)
        out.append(TrialStarted(spec, self.attempts[spec.trial_id]))
        self._run(steps, out)

    def _finish(self, out: list) -> None:
        c = self.counts
        self._enter(Phase.DONE)
        self.steps, self.step_i = [], 0
        msg = (f'sweep done: {c.completed} trials completed, {c.skipped} skipped (already in the journal), '
               f'{c.early_stopped} skipped by early stop, {c.failed} failed, {c.marked} marked for drift')
        self.result = Finished(c.failed == 0, msg)
        out.append(self.result)

    def _fail_sweep(self, message: str, out: list) -> None:
        self._enter(Phase.FAILED)
        self.steps, self.step_i = [], 0
        self.result = Finished(False, message)
        out.append(self.result)

    def _apply_done(self, step: st.Step, data: Any) -> None:
        """Record what a done step changed: the rig (steps.apply, the one rule) and the data
        the trial's outcome is made of (offsets, the window's facts)."""
        self.rig = st.apply(self.rig, step, spec=self.current, plan=self.plan)
        if isinstance(step, st.Tare) and self.current is not None:
            self._last_offsets, self._last_offsets_ns = offsets_of(data)
        if isinstance(step, st.Offsets):
            self._wind_on[step.when] = offsets_of(data)
        if isinstance(step, st.Record):
            self._record = dict(data or {})
            self._ref_offsets, self._ref_offsets_ns = self._last_offsets, self._last_offsets_ns

    def _on_done(self, data: Any, out: list) -> None:
        step = self.step
        self._apply_done(step, data)
        if self.phase == Phase.STOPPING:
            self._enter(Phase.CANCELLED)
            self.steps, self.step_i = [], 0
            self.result = Finished(False, f'cancelled: rig safe; {self.counts.completed} trials completed '
                                          'this run (rerun with resume to finish the plan)')
            out.append(self.result)
            return
        if self.phase == Phase.STOPPING_FAILED:
            self._fail_sweep(self._failure_message + '; rig safe', out)
            return
        if self.phase == Phase.SAFING:
            if self._cleared_while_safing:
                self._start_resume_settle(out, self.resume_delay_s())
            else:
                self._enter(Phase.SUSPENDED)
                self.steps, self.step_i = [], 0
            return
        if self.phase == Phase.RESUME_SETTLE:
            self._enter(Phase.TRIAL)
            self._next_trial(out)
            return
        if self.phase == Phase.FAILING:
            self._enter(Phase.TRIAL)
            self._next_trial(out)
            return
        self.step_i += 1
        if self.step is not None:
            self._issue(out)
        elif self.phase == Phase.FINAL:
            self._finish(out)
        else:
            self._complete_trial(out)

    def _complete_trial(self, out: list) -> None:
        spec = self.current
        assert spec is not None
        outcome: dict = {'attempt': self.attempts[spec.trial_id], 'window': self._record,
                         'accepted': True, 'drift_exceeded': False}
        if self._record is not None and self._record.get('complete') is False:
            self._redo_incomplete(spec, str(self._record.get('incomplete', 'data incomplete')), out)
            return
        bracket = self._bracket()
        if bracket is not None:
            rec = self._record or {}
            d = drift_check.check(self.plan.drift, bracket['before'], bracket['after'], spec.pitch_rad,
                                  spec.wind_speed_mps, self.plan.rig_or_default,
                                  rec.get('air_density_kgpm3'))
            exceeded = d.pop('drift_exceeded')
            why = d.pop('drift_why')
            outcome.update(d, drift_exceeded=exceeded, offsets=bracket)
            if exceeded:
                n = self.drift_repeats.get(spec.trial_id, 0)
                if self.plan.drift.policy == 'repeat' and n < self.plan.drift.max_repeats:
                    self.drift_repeats[spec.trial_id] = n + 1
                    self.counts.repeats += 1
                    outcome.update(accepted=False, repeat=True)
                    out.append(TrialCompleted(spec, outcome))
                    out.append(AbortWindow(spec, f'drift beyond the threshold ({why}): repeating'))
                    self._consecutive_failures = 0
                    self._enter(Phase.TRIAL)
                    self._next_trial(out)          # the same trial stays first in the queue
                    return
                self.counts.marked += 1
        elif self.plan.tare.brackets_trials:
            outcome['drift'] = 'unknown: offsets not reported'
        self.queue.pop(0)
        self.completed_specs.append(spec)
        self.counts.completed += 1
        self._consecutive_failures = 0
        out.append(TrialCompleted(spec, outcome))
        self._next_trial(out)

    def _bracket(self) -> Optional[dict]:
        """The offsets before and after the trial just recorded (for the drift check and the
        drift record in the bag), or None when either is missing."""
        if self.plan.tare.drift_offsets == 'wind_on':
            (before, b_ns), (after, a_ns) = (self._wind_on.get(k, (None, None)) for k in ('before', 'after'))
            method = 'wind_on'
        elif self.plan.tare.post_trial:
            before, b_ns = self._ref_offsets, self._ref_offsets_ns
            after, a_ns = self._last_offsets, self._last_offsets_ns
            method = 'wind_off'
        else:
            return None
        if before is None or after is None:
            return None
        return {'method': method, 'before': list(before), 'before_ns': b_ns, 'after': list(after),
                'after_ns': a_ns, 'correct': self.plan.drift.correct}

    def _redo_incomplete(self, spec: TrialSpec, why: str, out: list) -> None:
        """The window's data is not whole (samples missing, not in the bag): redo the trial."""
        n = self.data_redos.get(spec.trial_id, 0) + 1
        self.data_redos[spec.trial_id] = n
        give_up = n > MAX_DATA_REDOS
        reason = f'data incomplete: {why}' + ('; redone too often, given up' if give_up else '; redoing it')
        out.append(AbortWindow(spec, reason))
        out.append(TrialAborted(spec, reason, give_up))
        self.current = None
        if give_up:
            self.queue.pop(0)
            self.counts.failed += 1
            self._consecutive_failures += 1
            if self._consecutive_failures >= MAX_CONSECUTIVE_FAILURES:
                self._failure_message = f'{self._consecutive_failures} failures in a row, last: {reason}'
                self._enter(Phase.STOPPING_FAILED)
                self._run([st.MakeSafe(self.plan.wind_off_at_end, 'sweep failed')], out)
                return
            self._enter(Phase.TRIAL)
            self._next_trial(out)
            return
        self._start_resume_settle(out)     # let a stalled node recover before the redo

    def _abort_current(self, reason: str, final: bool, out: list) -> None:
        """End the running trial early (window ABORT if it was open)."""
        spec = self.current
        if spec is None:
            return
        if self.recording:
            out.append(AbortWindow(spec, reason))
        out.append(TrialAborted(spec, reason, final))
        if final:
            self.queue.pop(0)
            self.counts.failed += 1
        self.current = None

    def _on_failed(self, reason: str, out: list) -> None:
        step = self.step
        what = st.state_name(step)
        if isinstance(step, st.MakeSafe) or self.phase in phases.MAKING_SAFE:
            self._fail_sweep(f'could not make the rig safe ({what}): {reason}; check the rig by hand', out)
            return
        if self.phase == Phase.RESUME_SETTLE:
            self._enter(Phase.TRIAL)
            self._next_trial(out)
            return
        if self.phase == Phase.FINAL:
            self._fail_sweep(f'{what} failed after the last trial: {reason}', out)
            return
        self._consecutive_failures += 1
        spec = self.current
        redo = False
        if spec is not None:
            n = self.step_redos.get(spec.trial_id, 0) + 1
            self.step_redos[spec.trial_id] = n
            redo = n <= MAX_STEP_REDOS
        stop = self._consecutive_failures >= MAX_CONSECUTIVE_FAILURES
        note = '; redoing the trial once the rig is safe' if redo and not stop else \
            ('; failed again, given up' if spec is not None and not redo else '')
        # a sweep that stops leaves a pending redo unmeasured (not failed): --resume takes it up
        self._abort_current(f'{what} failed: {reason}{note}', final=not redo, out=out)
        if stop:
            self._failure_message = (f'{self._consecutive_failures} failures in a row, '
                                     f'last: {what}: {reason}')
            self._enter(Phase.STOPPING_FAILED)
            self._run([st.MakeSafe(self.plan.wind_off_at_end, 'sweep failed')], out)
            return
        self._enter(Phase.FAILING)
        self._run([st.MakeSafe(False, f'{what} failed')], out)     # then the next (or the same) trial

    def _suspend(self, reasons: tuple[str, ...], out: list) -> None:
        if not reasons:
            return
        self.suspend_reasons = reasons
        if self.phase in phases.HOLDS_SUSPEND:
            self._note_tripped(reasons)
            self._cleared_while_safing = False
            return
        if self.current is not None:
            tid = self.current.trial_id
            self.trips[tid] = self.trips.get(tid, 0) + 1
            give_up = self.trips[tid] >= self.plan.suspenders.max_trips_per_trial
            self._abort_current('suspended: ' + '; '.join(reasons)
                                + ('; tripped too often, given up' if give_up else ''), give_up, out)
        self._tripped = {}
        self._note_tripped(reasons)
        wind_off = any(suspender_of(r).wind_off for r in reasons)    # the suspenders' safe action
        self._enter(Phase.SAFING)
        self._cleared_while_safing = False
        self._run([st.MakeSafe(wind_off, '; '.join(reasons))], out)

    def _clear(self, out: list) -> None:
        self.suspend_reasons = ()
        if self.phase == Phase.SAFING:
            self._cleared_while_safing = True
        elif self.phase == Phase.SUSPENDED:
            self._start_resume_settle(out, self.resume_delay_s())

    def _note_tripped(self, reasons: Iterable[str]) -> None:
        for r in reasons:
            sus = suspender_of(r)
            self._tripped[sus.name] = sus

    def resume_delay_s(self) -> float:
        """The wait after the suspenders clear: the longest of those that tripped."""
        plan_s = self.plan.settle.resume_s
        return max((s.resume_delay_s(plan_s) for s in self._tripped.values()), default=plan_s)

    def _start_resume_settle(self, out: list, seconds: Optional[float] = None) -> None:
        self._enter(Phase.RESUME_SETTLE)
        self._tripped = {}
        self._run([st.Settle(self.plan.settle.resume_s if seconds is None else seconds, 'resume')], out)

    def _cancel(self, out: list) -> None:
        if self.phase in (Phase.STOPPING, Phase.STOPPING_FAILED):
            return
        if self.phase == Phase.IDLE:
            self._enter(Phase.CANCELLED)
            self.result = Finished(False, 'cancelled before the first trial')
            out.append(self.result)
            return
        self._abort_current('cancelled', final=False, out=out)
        self._enter(Phase.STOPPING)
        self._run([st.MakeSafe(self.plan.wind_off_at_end, 'cancel')], out)

    def _early_stop(self, ev: EarlyStop, out: list) -> None:
        if not self.plan.early_stop:
            return
        def in_set(t: TrialSpec) -> bool:     # the analysis may report a measured mean U
            return (t.body_config == ev.body_config
                    and abs(t.wind_speed_mps - ev.wind_speed_mps) <= EARLY_STOP_WIND_TOL_MPS
                    and abs(t.frequency_hz - ev.frequency_hz) <= EARLY_STOP_FREQ_TOL_HZ)
        measured = {t.pitch_rad for t in self.completed_specs if t.wings_attached and in_set(t)}
        if self.current is not None and self.current.wings_attached and in_set(self.current):
            measured.add(self.current.pitch_rad)
        keep: list[TrialSpec] = []
        for i, t in enumerate(self.queue):
            running = i == 0 and self.current is not None
            drop = not running and in_set(t) and (t.wings_attached or t.pitch_rad not in measured)
            if drop:
                self.counts.early_stopped += 1
                out.append(TrialSkipped(t, 'early stop: slope standard error target met'))
            else:
                keep.append(t)
        self.queue = keep
