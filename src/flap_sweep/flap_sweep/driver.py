"""The sweep driver: feeds the state machine, runs its steps and checks its suspenders.

Pure (no rclpy): ``Driver`` holds the sweep in progress (``SweepRun``) and the open window; it
turns the machine's effects into step generators (flap_sweep.rig_steps, through the ``port``),
journal lines and calls on its ``shell`` (the sweep node: publish an event, the drift offsets,
the status; the sweep is finished), and each ``tick`` advances the step and asks the suspenders
about the rig view's snapshot. flap_sweep.ros.sweep_node is the shell; a test can be another.
"""
from __future__ import annotations

from typing import Any, Optional, Protocol

from flap_sweep import phases
from flap_sweep import state_machine as sm
from flap_sweep import suspenders
from flap_sweep.rig_steps import StepError, StepPort, run_step
from flap_sweep.window import Window


class SweepRun:
    """One sweep in progress: its plan, trials, machine and journal, and the step being run."""

    def __init__(self, sweep_id: str, plan, trials, machine: sm.SweepMachine, journal) -> None:
        self.sweep_id = sweep_id
        self.plan = plan
        self.trials = trials
        self.machine = machine
        self.journal = journal
        self.runner = None           # generator of the current step
        self.runner_seq = 0
        self.cancel_sent = False
        self.suspended = False
        self.started_windows: set[str] = set()
        self.last_state = ''


class Shell(Protocol):
    """What the driver asks of the node around it."""
    log: Any                                               # .debug .info .warn .error

    def publish_event(self, kind: str, spec, stamp_ns: int,
                      window: Optional[Window] = None) -> None: ...   # 'START' | 'END' | 'ABORT'
    def publish_drift(self, run: SweepRun, completed: sm.TrialCompleted) -> None: ...
    def publish_status(self, run: SweepRun) -> None: ...
    def finished(self, run: SweepRun, result: sm.Finished) -> None: ...


class Driver:
    """Runs one ``SweepRun`` at a time on the rig seen through ``port`` (rig_steps.StepPort)."""

    def __init__(self, port: StepPort, shell: Shell, state_stale_s: float) -> None:
        self.port, self.shell, self.state_stale_s = port, shell, state_stale_s
        self.run: Optional[SweepRun] = None
        self.window: Optional[Window] = None
        self.window_opened_s = 0.0

    # ------------------------------------------------------------------ windows (for the steps)
    def open_window(self, window: Window) -> None:
        self.window = window
        self.window_opened_s = self.port.view.now()
        if self.run is not None:
            self.run.started_windows.add(window.spec.trial_id)
        self.shell.publish_event('START', window.spec, window.start_ns, window)

    def close_window(self, window: Window) -> None:
        self.shell.publish_event('END', window.spec, window.end_ns, window)
        self.window = None

    def abort_open_window(self) -> None:
        """ABORT the window left open (the node shuts down mid-trial)."""
        if self.window is not None:
            self.shell.publish_event('ABORT', self.window.spec, self.port.view.now_ns())
            self.window = None

    # ------------------------------------------------------------------ the machine
    def feed(self, event) -> None:
        r = self.run
        if r is None:
            return
        self._apply(r, r.machine.handle(event))

    def suspend(self, trip: str) -> None:
        """Suspend once for an event (a restarted node): the next suspender check clears it."""
        if self.run is not None and not self.run.machine.done:
            self.run.suspended = True
            self.feed(sm.Suspend((trip,)))

    def _apply(self, r: SweepRun, effects: list) -> None:
        log = self.shell.log
        new_step = False
        for e in effects:
            if isinstance(e, sm.Do):
                if r.runner is not None:
                    r.runner.close()
                r.runner, r.runner_seq = run_step(self.port, e.step), e.seq
                new_step = True
                log.debug(f'step {e.seq}: {e.step}')
            elif isinstance(e, sm.TrialStarted):
                r.started_windows.discard(e.spec.trial_id)
                r.journal.trial_started(e.spec, e.attempt)
                log.info(f'trial {r.machine.trial_index + 1}/{len(r.trials)} '
                         f'(attempt {e.attempt}): {e.spec.describe()}')
            elif isinstance(e, sm.TrialCompleted):
                r.journal.trial_completed(e.spec, e.outcome)
                self.shell.publish_drift(r, e)
            elif isinstance(e, sm.TrialAborted):
                r.journal.trial_aborted(e.spec, e.reason, e.final)
                log.warn(f'trial {e.spec.trial_id} aborted: {e.reason}')
            elif isinstance(e, sm.TrialSkipped):
                r.journal.trial_skipped(e.spec, e.reason)
            elif isinstance(e, sm.AbortWindow):
                if self.window is not None and self.window.spec.trial_id == e.spec.trial_id:
                    self.window = None
                if e.spec.trial_id in r.started_windows:
                    r.started_windows.discard(e.spec.trial_id)
                    self.shell.publish_event('ABORT', e.spec, self.port.view.now_ns())
            elif isinstance(e, sm.Finished):
                if r.runner is not None:
                    r.runner.close()
                    r.runner = None
                self.shell.finished(r, e)
                new_step = False
        if r.machine.state != r.last_state:
            r.last_state = r.machine.state
            self.shell.publish_status(r)
        if new_step:
            self._poll_runner(r)          # start the step now, not at the next tick

    # ------------------------------------------------------------------ every tick
    def tick(self, cancel_requested: bool = False) -> None:
        r = self.run
        if r is None:
            return
        if cancel_requested and not r.cancel_sent:
            r.cancel_sent = True
            self.feed(sm.Cancel())
        self._check_suspenders(r)
        self._poll_runner(r)

    def _poll_runner(self, r: SweepRun) -> None:
        """Advance the current step's generator once; feed its completion to the machine."""
        if r.runner is None or r.machine.done:
            return
        runner, seq = r.runner, r.runner_seq
        try:
            next(runner)
        except StopIteration as stop:
            if r.runner is runner:
                r.runner = None
                self.feed(sm.StepDone(seq, stop.value))
        except StepError as exc:
            if r.runner is runner:
                r.runner = None
                self.shell.log.error(f'step failed: {exc}')
                self.feed(sm.StepFailed(seq, str(exc)))

    def _check_suspenders(self, r: SweepRun) -> None:
        m = r.machine
        if m.phase in phases.NO_SUSPENDERS:
            return
        w = self.window
        flapping = w is not None and not w.spec.gliding and m.recording
        snap = self.port.view.snapshot(m.wind_hold_mps, 1.0 / w.spec.frequency_hz if flapping else 0.0,
                                       self.window_opened_s if flapping else None)
        reasons = suspenders.check(snap, suspenders.Limits(r.plan.suspenders, self.state_stale_s))
        if reasons and (not r.suspended or reasons != m.suspend_reasons):
            if not r.suspended:
                self.shell.log.error('SUSPENDED: ' + '; '.join(reasons))
            r.suspended = True
            self.feed(sm.Suspend(reasons))
        elif not reasons and r.suspended:
            r.suspended = False
            self.shell.log.info(f'suspenders clear: resuming after {m.resume_delay_s():g} s')
            self.feed(sm.Clear())
