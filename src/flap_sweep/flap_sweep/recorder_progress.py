"""How far the recorder has written the samples, so a recorder catching up is waited for.

The recorder's latched /recorder/disk status carries ``written_through_ns``: the stamp of the
newest /ft/wrench sample it has written to the bag (about once a second). A recorder slowed by a
busy host or a slow disk falls behind the DAQ but loses nothing while its backlog fits in the
block writer's history (flap_common.ros.qos.BLOCK_HISTORY_S, twice over for the recorder); it
confirms a trial late. Redoing that trial would cost tunnel time for data that is on its way,
so the window check waits while the recorder is behind the window's END and still writing.
A recorder that stopped writing (stalled, killed) gets no extra time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

STALL_S = 3.0            # no advance for this long (three statuses): the recorder is not writing


@dataclass
class RecorderProgress:
    """The newest sample stamp the recorder reported written and when (steady s) it last advanced."""
    written_ns: int = 0
    advanced_at: float = -math.inf

    def update(self, now: float, written_ns: int) -> None:
        """A /recorder/disk status at steady time ``now`` saying ``written_ns``."""
        if written_ns > self.written_ns:
            self.written_ns, self.advanced_at = int(written_ns), float(now)

    def catching_up(self, now: float, end_ns: int) -> bool:
        """Behind ``end_ns`` and still writing: its confirmation of a window ending then is coming."""
        return self.written_ns < end_ns and now - self.advanced_at <= STALL_S

    def behind_s(self, end_ns: int) -> float:
        """How far behind ``end_ns`` the written samples are [s] (0 when past it)."""
        return max(0, end_ns - self.written_ns) / 1e9 if self.written_ns else math.inf

    def describe(self, now: float, end_ns: int) -> str:
        """'; its samples written to ... (last advanced ... s ago)' for a failure message ('' if
        never reported): tells a recorder that hung from one that writes but did not confirm."""
        if not self.written_ns:
            return ''
        rel = (self.written_ns - end_ns) / 1e9
        return (f'; it had written the samples to {abs(rel):.1f} s {"past" if rel >= 0 else "before"} '
                f'END, last advancing {now - self.advanced_at:.0f} s ago')
