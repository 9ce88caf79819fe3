"""Terminal progress of a running sweep: trial i/N, state, ETA, and the last trial result.

On a terminal the status line is redrawn in place; otherwise (CI, a log file) one line is
printed per trial/state change. Results of the live analysis are printed as they arrive.
Angles are shown in degrees (the paper's convention); everything on the wire is radians.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from typing import Optional, TextIO


NOTABLE_STATES = ('SUSPENDED', 'PAUSED', 'DONE', 'FAILED', 'CANCELLED', 'ABORTED')


# what each suspender (flap_sweep.suspenders, the sweep node's restart watch) waits for, by the
# start of its reason; the sweep resumes by itself once none is tripped
_WAITING_FOR = (
    ('sensor stale: last /ft/status', 'a fresh /ft/status from daq_node (is it running? reachable?)'),
    ('sensor stale: the DAQ reports', 'the DAQ to report ok on /ft/status again: its lossless stream '
     'back at full rate with nothing dropped (CPU starvation or a stalled /ft/wrench_block reader: '
     'see /diagnostics)'),
    ('sensor saturated', 'the F/T load back below its saturation fraction (unload the sensor)'),
    ('motor state stale', 'a fresh /motor/state from motor_node'),
    ('motor FAULT', 'the motor fault to be cleared (/motor/reset)'),
    ('motor ESTOP', 'the e-stop to be released and cleared (/motor/reset)'),
    ('wind not measured', 'the wind measurement named above to publish (the tunnel reports no speed '
     'without it)'),
    ('wind out of band', "the wind back within the band around the trial's speed"),
    ('wingbeats stopped', '/motor/wingbeat again (is the wing motor turning?)'),
)


def waiting_for(reason: str) -> str:
    """What a suspension reason waits for, in words an operator can act on."""
    for prefix, what in _WAITING_FOR:
        if reason.startswith(prefix):
            return what
    if 'restarted' in reason:
        return 'the sweep to re-command and re-tare the rig (automatic)'
    return 'the condition above to clear'


def suspension_lines(reason: str) -> list[str]:
    """The lines flap-sweep prints when the sweep is suspended for ``reason`` ('; '-joined)."""
    parts = [r for r in reason.split('; ') if r] or [reason]
    lines = [f'SUSPENDED: {reason}']
    for part in dict.fromkeys(waiting_for(r) for r in parts):
        lines.append(f'  waiting for {part}')
    lines.append('  the sweep resumes by itself once this clears (Ctrl+C: safe stop)')
    return lines


def format_angle(deg: float) -> str:
    """'+2', '-7.5', '+13.5': the lab's half-degree angles stay readable (no '-8' for -7.5)."""
    text = f'{deg:+.2f}'.rstrip('0').rstrip('.')
    return '+0' if text in ('-0', '+0') else text


def format_eta(seconds: float) -> str:
    if not math.isfinite(seconds):
        return '?'
    seconds = max(0, int(round(seconds)))
    m, s = divmod(seconds, 60)
    h, m = divmod(m, 60)
    return f'{h}:{m:02d}:{s:02d}' if h else f'{m}:{s:02d}'


class ProgressDisplay:
    """Feed it sweep feedback (``feedback``) and live results (``result``); thread-safe."""

    def __init__(self, out: Optional[TextIO] = None, tty: Optional[bool] = None) -> None:
        self.out = out or sys.stdout
        self.tty = self.out.isatty() if tty is None else tty
        self._lock = threading.Lock()
        self._last_key = None
        self._line = ''
        self.n_results = 0
        self.last_result = ''
        self.trial_index = -1
        self.n_trials = 0
        self.started = time.monotonic()

    def feedback(self, fb) -> None:
        """A RunSweep feedback (trial_index, n_trials, spec, state, eta_s)."""
        spec = fb.spec
        self.trial_index, self.n_trials = int(fb.trial_index), int(fb.n_trials)
        width = len(str(fb.n_trials))
        wind = 'wind off' if spec.wind_speed_mps == 0.0 else f'U {spec.wind_speed_mps:g} m/s'
        what = (f'{wind}, f {spec.frequency_hz:g} Hz, '
                f'alpha {format_angle(math.degrees(spec.pitch_rad))} deg, '
                f'{"wings" if spec.wings_attached else "body only"}')
        line = (f'[{fb.trial_index + 1:>{width}}/{fb.n_trials}] {fb.state:<12} {what:<46} '
                f'ETA {format_eta(fb.eta_s)}  elapsed {format_eta(time.monotonic() - self.started)}')
        # off a terminal: one line per trial, plus the states an operator must see
        key = (fb.trial_index, fb.state if fb.state in NOTABLE_STATES else '')
        with self._lock:
            if self.tty:
                self._draw(line)
            elif key != self._last_key:
                print(line, file=self.out, flush=True)
            self._last_key = key

    def result(self, msg) -> None:
        """A flap_msgs/TrialResult from the live analysis."""
        spec = msg.spec
        if msg.valid:
            text = (f'  result {spec.trial_id}: St {msg.strouhal:.3f}  C_M,LE {msg.cm_le:+.4f}  '
                    f'C_L {msg.cl:+.3f}  C_D {msg.cd:+.3f}  ({msg.n_wingbeats_used} wingbeats'
                    f'{", body-subtracted" if msg.body_subtracted else ""})')
        else:
            text = f'  result {spec.trial_id}: not reduced: {msg.message}'
        with self._lock:
            self.n_results += 1
            self.last_result = text
            self._print_above(text)

    def message(self, text: str) -> None:
        with self._lock:
            self._print_above(text)

    def _draw(self, line: str) -> None:
        self._line = line
        self.out.write('\r\x1b[2K' + line)
        self.out.flush()

    def _print_above(self, text: str) -> None:
        if self.tty and self._line:
            self.out.write('\r\x1b[2K' + text + '\n' + self._line)
            self.out.flush()
        else:
            print(text, file=self.out, flush=True)

    def finish(self) -> None:
        with self._lock:
            if self.tty and self._line:
                self.out.write('\n')
                self.out.flush()
            self._line = ''
