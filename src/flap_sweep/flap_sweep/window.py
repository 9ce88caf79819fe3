"""The averaging window of one trial: when it closes, from the wingbeat stamps (int ns).

START opens the window at ``start_ns``. A flapping window closes ``margin`` after the
(n+1)-th wingbeat stamp later than START, so the n complete wingbeats between consecutive
stamps all lie inside [START, END] (the contract in DESIGN.md). A gliding window closes
``duration_s`` after START.
"""
from __future__ import annotations

from typing import Optional

from flap_sweep.steps import window_margin_s
from flap_sweep.trials import TrialSpec

NS = 1_000_000_000


class Window:
    """Counts wingbeats inside an open window and says when (and at which stamp) it closes."""

    def __init__(self, spec: TrialSpec, start_ns: int) -> None:
        self.spec = spec
        self.start_ns = int(start_ns)
        self.stamps: list[int] = []
        self._end_ns: Optional[int] = None
        if spec.gliding:
            self._end_ns = self.start_ns + int(round(spec.duration_s * NS))

    def add_wingbeat(self, stamp_ns: int) -> None:
        """A /motor/wingbeat stamp; stamps at or before START, or repeated, are ignored."""
        stamp_ns = int(stamp_ns)
        if self.spec.gliding or stamp_ns <= self.start_ns or self._end_ns is not None:
            return
        if self.stamps and stamp_ns <= self.stamps[-1]:
            return
        self.stamps.append(stamp_ns)
        if len(self.stamps) == self.spec.n_wingbeats + 1:
            self._end_ns = stamp_ns + int(round(window_margin_s(self.spec.frequency_hz) * NS))

    @property
    def end_ns(self) -> Optional[int]:
        """The END stamp once known (flapping: after the (n+1)-th wingbeat), else None."""
        return self._end_ns

    def closed(self, now_ns: int) -> bool:
        """True once END is known and the clock has reached it."""
        return self._end_ns is not None and int(now_ns) >= self._end_ns

    @property
    def n_complete_wingbeats(self) -> int:
        return max(0, len(self.stamps) - 1)

    def last_activity_ns(self) -> int:
        """Stamp of the latest wingbeat (or START): lets the driver notice stopped wingbeats."""
        return self.stamps[-1] if self.stamps else self.start_ns


class SampleCoverage:
    """Which stretches of time the F/T samples cover, from the /ft/wrench_block headers.

    A block of ``n`` samples at ``rate`` stamped ``t0`` holds samples at t0 + k / rate. A
    window [START, END] is covered when samples run from START to END with no gap between
    consecutive samples longer than ``max_gap_periods`` sample periods. Old blocks are
    forgotten after ``keep_s`` so the memory stays bounded.
    """

    def __init__(self, keep_s: float = 300.0) -> None:
        self.keep_ns = int(keep_s * NS)
        self._blocks: list[tuple[int, int, float]] = []   # (first stamp, last stamp, period ns)

    def add_block(self, stamp_ns: int, n_samples: int, rate_hz: float) -> None:
        if n_samples <= 0 or rate_hz <= 0:
            return
        period = NS / rate_hz
        first = int(stamp_ns)
        self._blocks.append((first, first + int(round((n_samples - 1) * period)), period))
        if len(self._blocks) > 1 and first < self._blocks[-2][0]:
            self._blocks.sort()
        horizon = self._blocks[-1][1] - self.keep_ns
        while self._blocks and self._blocks[0][1] < horizon:
            self._blocks.pop(0)

    @property
    def latest_ns(self) -> Optional[int]:
        """Stamp of the newest sample seen, or None."""
        return max((b[1] for b in self._blocks), default=None)

    def gaps(self, start_ns: int, end_ns: int, max_gap_periods: float = 5.0) -> list[tuple[int, int]]:
        """The stretches inside [start_ns, end_ns] without samples, longer than the tolerance."""
        inside = [b for b in self._blocks if b[1] >= start_ns and b[0] <= end_ns]
        if not inside:
            return [(int(start_ns), int(end_ns))]
        tol = max_gap_periods * max(b[2] for b in inside)
        out: list[tuple[int, int]] = []
        reach = int(start_ns)               # samples are known up to here
        for first, last, _ in inside:
            if first - reach > tol:
                out.append((reach, first))
            reach = max(reach, last)
        if end_ns - reach > tol:
            out.append((reach, int(end_ns)))
        return out
