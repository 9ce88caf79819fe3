"""The recorder's /ft/wrench: every sample of the lossless /ft/wrench_block, as WrenchStamped CDR.

The live /ft/wrench is best effort (a viewer stream, docs/qos.md), so the recorder takes the
reliable blocks and writes each sample to the bag as the contract's /ft/wrench
geometry_msgs/WrenchStamped with its own stamp (``t0 + round(k * 1e9 / rate)``, the DAQ's clock
rule, flap_analysis.wrench_input.block_stamps), encoded by the one codec
(flap_common.wrench_cdr). Offline users see no change.

``BlockSamples`` also keeps the books: blocks carry the device index of their first sample, so a
block that never arrived (the reader fell further behind than the writer's history) shows as a
jump in ``first_index``, and the samples lost are counted exactly (``lost``, ``gaps``). A jump
backwards is a restarted DAQ (its counter starts again): counted in ``restarts``, not as a loss.
Pure: no rclpy.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from flap_analysis.wrench_input import block_stamps
from flap_common.wrench_cdr import encode_wrench_stamped


@dataclass(frozen=True)
class Gap:
    """Samples missing between two blocks: indices [first_index, first_index + n)."""
    first_index: int
    n: int
    after_ns: int          # stamp of the last sample before the gap
    before_ns: int         # stamp of the first sample after it


class BlockSamples:
    """Expands blocks into per-sample CDR records and counts what never arrived."""

    def __init__(self) -> None:
        self.next_index: Optional[int] = None
        self.samples = 0            # expanded so far
        self.blocks = 0
        self.lost = 0               # samples in index gaps
        self.gaps: list[Gap] = []   # the latest gaps (the count is ``n_gaps``)
        self.n_gaps = 0
        self.restarts = 0
        self._last_ns: Optional[int] = None

    def expand(self, t0_ns: int, sample_rate_hz: float, first_index: int, frame_id: str,
               wrench: np.ndarray) -> tuple[list[bytes], np.ndarray, Optional[Gap]]:
        """(records, their stamps, the gap before this block or None) for one block."""
        w = np.asarray(wrench, dtype=np.float64).reshape(-1, 6)
        n = w.shape[0]
        stamps = block_stamps(t0_ns, n, sample_rate_hz)
        gap = None
        if self.next_index is not None and n:
            if first_index > self.next_index:
                gap = Gap(self.next_index, first_index - self.next_index,
                          self._last_ns if self._last_ns is not None else int(stamps[0]), int(stamps[0]))
                self.lost += gap.n
                self.n_gaps += 1
                self.gaps = (self.gaps + [gap])[-20:]
            elif first_index < self.next_index:
                self.restarts += 1
        if n:
            self.next_index = int(first_index) + n
            self._last_ns = int(stamps[-1])
        self.samples += n
        self.blocks += 1
        return encode_wrench_stamped(stamps, w, frame_id), stamps, gap
