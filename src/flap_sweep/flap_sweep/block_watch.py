"""Notices that /ft/wrench_block stopped reaching the recorder while the DAQ goes on publishing.

The recorder writes every sample from the reliable blocks. If its reader stops receiving them
(seen with Fast DDS after the recorder was suspended), nothing else would say so: the bag's
/ft/wrench just ends while wingbeats and events go on, and every later trial is refused as
incomplete. The DAQ's own /ft/status (recorded too) says how far acquisition has got: when the
newest status is stamped more than ``stall_s`` after the newest block sample and the DAQ's
published count has grown meanwhile, and that stays so for ``confirm_s`` of the recorder's own
time (a backlog delivered after a stall catches up well within it), the block stream is stalled.
The recorder then says so and subscribes afresh; what never arrived is counted as lost by the
index jump (flap_sweep.block_samples). Pure: no rclpy.
"""
from __future__ import annotations

from typing import Optional

from flap_common.timeutil import NS


class BlockWatch:
    """Compare the newest block sample with the DAQ's newest status; say when to resubscribe."""

    def __init__(self, stall_s: float = 3.0, confirm_s: float = 2.0, retry_s: float = 10.0) -> None:
        if not (stall_s > 0 and confirm_s >= 0 and retry_s > 0):
            raise ValueError('block watch: need stall_s > 0, confirm_s >= 0, retry_s > 0')
        self.stall_ns = int(stall_s * NS)
        self.confirm_s, self.retry_s = float(confirm_s), float(retry_s)
        self.block_ns: Optional[int] = None     # newest block sample stamp
        self.status_ns: Optional[int] = None    # newest /ft/status stamp
        self.total_at_block: Optional[int] = None   # DAQ samples_total of the first status after it
        self.total = 0
        self._suspect_since: Optional[float] = None
        self._quiet_until = -1.0
        self.resubscribes = 0

    def block(self, last_sample_ns: int) -> None:
        """A block arrived whose last sample is stamped ``last_sample_ns``."""
        if self.block_ns is None or last_sample_ns > self.block_ns:
            self.block_ns = int(last_sample_ns)
        self.total_at_block = None
        self._suspect_since = None

    def status(self, stamp_ns: int, samples_total: int) -> None:
        """A /ft/status: its stamp and the DAQ's count of samples published."""
        if self.status_ns is None or stamp_ns > self.status_ns:
            self.status_ns = int(stamp_ns)
            self.total = int(samples_total)
        if self.total_at_block is None:
            self.total_at_block = int(samples_total)

    def lag_s(self) -> float:
        """How far the newest status is ahead of the newest block sample [s] (0: unknown)."""
        if self.block_ns is None or self.status_ns is None:
            return 0.0
        return max(0.0, (self.status_ns - self.block_ns) / NS)

    def check(self, now_s: float) -> Optional[str]:
        """Why the block subscription should be made afresh now, or None."""
        stalled = (self.block_ns is not None and self.status_ns is not None
                   and self.status_ns - self.block_ns > self.stall_ns
                   and self.total_at_block is not None and self.total > self.total_at_block)
        if not stalled or now_s < self._quiet_until:
            if not stalled:
                self._suspect_since = None
            return None
        if self._suspect_since is None:
            self._suspect_since = now_s
            return None
        if now_s - self._suspect_since < self.confirm_s:
            return None
        self._suspect_since = None
        self._quiet_until = now_s + self.retry_s
        self.resubscribes += 1
        return (f'no /ft/wrench_block for {self.lag_s():.1f} s of DAQ time while the DAQ published '
                f'{self.total - self.total_at_block} samples (its /ft/status)')
