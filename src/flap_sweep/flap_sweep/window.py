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
