"""F/T samples into the analysis: raw WrenchStamped records and WrenchBlock messages to arrays.

One home for what the bag reader and the live node both do with /ft/wrench and /ft/wrench_block:
decode a batch of CDR records (keeping the good ones when one is corrupt), and turn a block's
first stamp and rate into per-sample stamps.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from flap_common.timeutil import stamp_to_ns
from flap_common.wrench_cdr import CdrError, decode_wrench_stamped

WRENCH_FIELDS = ('fx', 'fy', 'fz', 'tx', 'ty', 'tz')


def decode_records(records: Sequence[bytes]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(t_ns (n,), wrench (n, 6), errors): a batch decode, record by record when a record is bad."""
    try:
        t, w = decode_wrench_stamped(records)
        return t, w, []
    except CdrError:
        pass
    ts, ws, errors = [], [], []
    for raw in records:
        try:
            t, w = decode_wrench_stamped([raw])
        except CdrError as exc:
            errors.append(str(exc))
            continue
        ts.append(t)
        ws.append(w)
    if not ts:
        return np.empty(0, np.int64), np.empty((0, 6)), errors
    return np.concatenate(ts), np.concatenate(ws), errors


def block_stamps(t0_ns: int, n: int, sample_rate_hz: float) -> np.ndarray:
    """Stamps of a block's ``n`` samples: ``t0 + round(k * 1e9 / rate)`` (the DAQ's clock rule)."""
    if not sample_rate_hz > 0:
        raise ValueError(f'block sample_rate_hz must be > 0, got {sample_rate_hz}')
    return int(t0_ns) + np.round(np.arange(int(n)) * (1e9 / sample_rate_hz)).astype(np.int64)


def block_arrays(msg) -> tuple[np.ndarray, np.ndarray]:
    """(t_ns, wrench (n, 6)) of a WrenchBlock-like object (header stamp of the first sample)."""
    n = len(msg.fx)
    t = block_stamps(stamp_to_ns(msg.header.stamp), n, msg.sample_rate_hz)
    w = np.column_stack([np.asarray(getattr(msg, k), dtype=float) for k in WRENCH_FIELDS])
    return t, w
