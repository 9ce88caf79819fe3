"""The live analysis' health on /diagnostics: counters fed by the node, levels from thresholds.

Pure. ``AnalysisTracker`` follows the trials of the current sweep by their stamps: every END
that arrived (``on_event``) is pending until its TrialResult is published (``on_result``) or the
window is ABORTed. From that:

- lag: how far the analysis is behind the newest trial END, in trials (ENDs not analysed yet)
  and in seconds of stamp (newest END minus the END of the oldest trial not analysed yet);
- late trials: results published only after a later trial had already ended;
- invalid trials: their count and the last reason.

The counters start over when a new sweep_id appears. ``assess`` turns them into OK/WARN/ERROR
with ``AnalysisLimits`` (the node's diag_* parameters).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from flap_common.codes import DiagnosticLevel, TrialEventCode
from flap_common.timeutil import NS

OK, WARN, ERROR = DiagnosticLevel.OK, DiagnosticLevel.WARN, DiagnosticLevel.ERROR
START, END, ABORT = TrialEventCode.START, TrialEventCode.END, TrialEventCode.ABORT


@dataclass(frozen=True)
class AnalysisLimits:
    """Thresholds; a count threshold of 0 is off. WARN at >= warn, ERROR at >= error."""

    lag_warn_trials: int = 2
    lag_error_trials: int = 10
    lag_warn_s: float = 60.0
    lag_error_s: float = 300.0
    late_warn: int = 3
    invalid_warn: int = 1
    invalid_error: int = 0

    def check(self) -> None:
        """Raise ValueError naming the pair whose WARN threshold lies above its ERROR one."""
        for name, warn, error in (('lag_*_trials', self.lag_warn_trials, self.lag_error_trials),
                                  ('lag_*_s', self.lag_warn_s, self.lag_error_s),
                                  ('invalid_*', self.invalid_warn, self.invalid_error)):
            if warn > 0 and error > 0 and warn > error:
                raise ValueError(f'diag {name}: the WARN threshold ({warn}) is above the ERROR '
                                 f'threshold ({error}); lower the WARN one or raise the ERROR one')


@dataclass
class AnalysisStats:
    sweep_id: str = ''
    trials_ended: int = 0
    trials_analysed: int = 0
    trials_invalid: int = 0
    last_invalid_reason: str = ''
    trials_late: int = 0
    lag_trials: int = 0
    lag_s: float = 0.0
    newest_end_ns: Optional[int] = None


@dataclass
class Health:
    level: int
    message: str
    values: dict = field(default_factory=dict)


class AnalysisTracker:
    """Feed it the /sweep/events and the published results; read ``stats``."""

    def __init__(self) -> None:
        self.sweep_id = ''
        self._reset('')

    def _reset(self, sweep_id: str) -> None:
        self.sweep_id = sweep_id
        self._pending: dict[tuple[str, str], int] = {}    # (sweep_id, trial_id) -> END stamp
        self._newest_end: Optional[int] = None
        self.ended = self.analysed = self.invalid = self.late = 0
        self.last_invalid = ''

    def _sweep(self, sweep_id: str) -> None:
        if sweep_id != self.sweep_id and sweep_id:
            self._reset(sweep_id)

    def on_event(self, event: int, sweep_id: str, trial_id: str, stamp_ns: int) -> None:
        self._sweep(sweep_id)
        key = (sweep_id, trial_id)
        if event == END:
            self.ended += 1
            self._pending[key] = int(stamp_ns)
            self._newest_end = int(stamp_ns) if self._newest_end is None else max(self._newest_end, int(stamp_ns))
        elif event in (START, ABORT):
            self._pending.pop(key, None)     # a redo or an abort: that window is never reduced

    def on_result(self, sweep_id: str, trial_id: str, end_ns: int, valid: bool, message: str) -> None:
        self._sweep(sweep_id)
        self.analysed += 1
        self._pending.pop((sweep_id, trial_id), None)
        if self._newest_end is not None and self._newest_end > end_ns:
            self.late += 1                  # a later trial had ended before this one was reduced
        if not valid:
            self.invalid += 1
            self.last_invalid = message or '(no reason given)'

    @property
    def stats(self) -> AnalysisStats:
        lag_s = 0.0
        if self._pending and self._newest_end is not None:
            lag_s = (self._newest_end - min(self._pending.values())) / NS
        return AnalysisStats(self.sweep_id, self.ended, self.analysed, self.invalid, self.last_invalid,
                             self.late, len(self._pending), lag_s, self._newest_end)


def _at(value: float, threshold: float) -> bool:
    return threshold > 0 and value >= threshold


def assess(s: AnalysisStats, limits: AnalysisLimits = AnalysisLimits()) -> Health:
    """The level, a one-line message (the worst problem first) and the key/values to publish."""
    errors: list[str] = []
    warns: list[str] = []
    lag = f'{s.lag_trials} trial(s), {s.lag_s:.1f} s of stamp behind the newest END'
    if _at(s.lag_trials, limits.lag_error_trials) or _at(s.lag_s, limits.lag_error_s):
        errors.append(f'analysis lags: {lag}')
    elif _at(s.lag_trials, limits.lag_warn_trials) or _at(s.lag_s, limits.lag_warn_s):
        warns.append(f'analysis lags: {lag}')
    invalid = f'{s.trials_invalid} invalid trial(s), last: {s.last_invalid_reason}'
    if _at(s.trials_invalid, limits.invalid_error):
        errors.append(invalid)
    elif _at(s.trials_invalid, limits.invalid_warn):
        warns.append(invalid)
    if _at(s.trials_late, limits.late_warn):
        warns.append(f'{s.trials_late} trial(s) reduced only after the next trial had ended')
    if errors:
        level, message = ERROR, '; '.join(errors + warns)
    elif warns:
        level, message = WARN, '; '.join(warns)
    else:
        level, message = OK, (f'{s.trials_analysed} trial(s) analysed, {s.lag_trials} pending'
                              if s.trials_ended or s.trials_analysed else 'waiting for trials')
    values = {
        'sweep_id': s.sweep_id, 'trials_ended': s.trials_ended, 'trials_analysed': s.trials_analysed,
        'trials_invalid': s.trials_invalid, 'last_invalid_reason': s.last_invalid_reason,
        'trials_late': s.trials_late, 'lag_trials': s.lag_trials, 'lag_s': f'{s.lag_s:.3f}',
        'newest_end_stamp_ns': '' if s.newest_end_ns is None else s.newest_end_ns,
    }
    return Health(level, message, values)
