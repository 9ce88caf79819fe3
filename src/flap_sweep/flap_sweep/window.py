"""The averaging window of one trial: when it closes, from the wingbeat stamps (int ns).

START opens the window at ``start_ns``. A flapping window closes ``margin`` after the
(n+1)-th wingbeat stamp at or after START, so the n complete wingbeats between consecutive
stamps all lie inside [START, END] (the contract in DESIGN.md; flap_common.window holds the one
rule, a closed window). A gliding window closes
``duration_s`` after START.

A window with a stopping rule (``WindowRule``, from the plan's ``stop``; issue 27) closes
earlier: when the live analysis says the answer is known after n >= min_wingbeats whole
wingbeats (``stop_at``: END ``margin`` after the mark that completes the n-th wingbeat), and at
``max_wingbeats`` at the latest. ``end_reason`` and ``end_wingbeats`` say why and after how many.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from flap_common.timeutil import NS
from flap_common.window import wingbeats_needed, window_margin_s

from flap_sweep.trials import TrialSpec


@dataclass(frozen=True)
class WindowRule:
    """The stopping rule of one window, as START carries it (TrialSpec.stop_*; 0 = no target)."""
    se_cm: float
    se_moment_nm: float
    min_wingbeats: int
    max_wingbeats: int          # capped at the spec's n_wingbeats

    @classmethod
    def for_spec(cls, rule: Any, spec: TrialSpec) -> Optional['WindowRule']:
        """The plan's StopRule (flap_sweep.plan.StopRule or None) applied to ``spec``: None when
        there is none, the trial glides, or its count leaves nothing to stop early."""
        if rule is None or spec.gliding or spec.n_wingbeats <= rule.min_wingbeats:
            return None
        return cls(float(rule.se_cm or 0.0), float(rule.se_moment_nm or 0.0), int(rule.min_wingbeats),
                   int(min(rule.max_wingbeats, spec.n_wingbeats)))


class Window:
    """Counts wingbeats inside an open window and says when (and at which stamp) it closes."""

    def __init__(self, spec: TrialSpec, start_ns: int, rule: Optional[WindowRule] = None) -> None:
        self.spec = spec
        self.start_ns = int(start_ns)
        self.rule = None if spec.gliding else rule
        self.stamps: list[int] = []
        self._end_ns: Optional[int] = None
        self.end_reason = ''          # '' = ran its count; 'stopped: ...' (issue 27)
        self.end_wingbeats = 0        # whole wingbeats of a stopped window
        self._count = spec.n_wingbeats if self.rule is None else self.rule.max_wingbeats
        if spec.gliding:
            self._end_ns = self.start_ns + int(round(spec.duration_s * NS))

    def add_wingbeat(self, stamp_ns: int) -> None:
        """A /motor/wingbeat stamp; stamps before START (the window is [START, END], closed), or
        repeated, are ignored."""
        stamp_ns = int(stamp_ns)
        if self.spec.gliding or stamp_ns < self.start_ns or self._end_ns is not None:
            return
        if self.stamps and stamp_ns <= self.stamps[-1]:
            return
        self.stamps.append(stamp_ns)
        if len(self.stamps) == wingbeats_needed(self._count):
            self._end_ns = self._after(stamp_ns)
            if self._count < self.spec.n_wingbeats:
                self.end_reason = f'stopped: max_wingbeats {self._count} reached'
                self.end_wingbeats = self._count

    def _after(self, stamp_ns: int) -> int:
        return stamp_ns + int(round(window_margin_s(self.spec.frequency_hz) * NS))

    def stop_at(self, stamp_ns: int, n_wingbeats: int, why: str) -> str:
        """The live analysis says the answer is known after ``n_wingbeats`` whole wingbeats,
        the last one completed by the mark ``stamp_ns``: close the window there. Returns '' when
        done, else why not (no rule, already closing, before START, fewer than min_wingbeats)."""
        stamp_ns, n = int(stamp_ns), int(n_wingbeats)
        if self.rule is None:
            return 'the window has no stopping rule'
        if self._end_ns is not None:
            return 'the window is already closing'
        if stamp_ns <= self.start_ns:
            return f'the stop is stamped {stamp_ns} ns, not after START ({self.start_ns} ns)'
        if n < self.rule.min_wingbeats:
            return f'{n} wingbeats is fewer than min_wingbeats {self.rule.min_wingbeats}'
        if n > self._count:
            return f'{n} wingbeats is more than the window\'s {self._count}'
        self._end_ns = self._after(stamp_ns)
        self.stamps = [s for s in self.stamps if s <= stamp_ns]
        self.end_reason = f'stopped: {why}'
        self.end_wingbeats = n
        return ''

    @property
    def end_ns(self) -> Optional[int]:
        """The END stamp once known (flapping: after the (n+1)-th wingbeat), else None."""
        return self._end_ns

    def closed(self, now_ns: int) -> bool:
        """True once END is known and the clock has reached it."""
        return self._end_ns is not None and int(now_ns) >= self._end_ns

    @property
    def n_complete_wingbeats(self) -> int:
        return self.end_wingbeats or max(0, len(self.stamps) - 1)

    def last_activity_ns(self) -> int:
        """Stamp of the latest wingbeat (or START): lets the driver notice stopped wingbeats."""
        return self.stamps[-1] if self.stamps else self.start_ns



class SampleCounter:
    """Whether the DAQ kept streaming through a window, from its ~1 Hz /ft/status counters.

    No extra reader on the 9 kHz stream: each DaqStatus gives (stamp, samples_total, rate,
    effective rate). A window [START, END] passes when statuses bracket it, the counter never
    went back (a restarted DAQ starts from 0), it grew by at least ``min_fraction`` of the
    configured rate over the bracket and no status in it reports a stall (effective rate below
    ``STALLED_FRACTION``). Coarse on purpose: a loaded machine makes the DAQ publish late, not
    lose samples; the recorder checks every sample stamp of the window in the bag.
    """

    STALLED_FRACTION = 0.1

    def __init__(self, keep: int = 900) -> None:
        self.keep = keep
        self._points: list[tuple[int, int, float, float]] = []   # (stamp, total, rate, effective)

    def add_status(self, stamp_ns: int, samples_total: int, rate_hz: float, effective_hz: float) -> None:
        self._points.append((int(stamp_ns), int(samples_total), float(rate_hz), float(effective_hz)))
        if len(self._points) > self.keep:
            del self._points[: len(self._points) - self.keep]

    @property
    def latest(self) -> Optional[tuple[int, int, float, float]]:
        return self._points[-1] if self._points else None

    def has_status_after(self, stamp_ns: int) -> bool:
        return bool(self._points) and self._points[-1][0] >= stamp_ns

    def streaming_since(self, stamp_ns: int) -> bool:
        """A status stamped after ``stamp_ns`` reports the DAQ streaming (not stalled)."""
        p = self.latest
        return p is not None and p[0] >= stamp_ns and p[3] >= self.STALLED_FRACTION * p[2]

    def check(self, start_ns: int, end_ns: int, min_fraction: float = 0.25,
              need_after: bool = True) -> str:
        """'' if the DAQ streamed throughout [start_ns, end_ns], else why not.

        ``need_after`` False: the recorder has already confirmed every sample stamp of the window
        in the bag, so the statuses so far need only show no restart and no stall (the count
        over the window needs the status after END, which the recorder's check stands in for)."""
        before = [p for p in self._points if p[0] <= start_ns]
        after = [p for p in self._points if p[0] >= end_ns]
        if not before:
            return 'no /ft/status from before START'
        if not after and need_after:
            return 'no /ft/status after END (the DAQ stopped?)'
        last = after[0][0] if after else self._points[-1][0]
        span = [p for p in self._points if before[-1][0] <= p[0] <= last]
        if any(b[1] < a[1] for a, b in zip(span, span[1:])):
            return 'the DAQ restarted inside the window (its sample counter went back)'
        stalled = [p for p in span[1:] if p[3] < self.STALLED_FRACTION * p[2]]
        if stalled:
            return (f'the DAQ stalled around the window (effective rate {stalled[0][3]:.0f} Hz of '
                    f'{stalled[0][2]:.0f} Hz)')
        if not after:
            return ''
        s0, s1 = span[0], span[-1]
        expected = s0[2] * (s1[0] - s0[0]) / NS
        got = s1[1] - s0[1]
        if got < min_fraction * expected:
            return (f'only {got} of ~{expected:.0f} F/T samples were published between the statuses '
                    f'around the window')
        return ''
