"""Re-record a contract bag the way the recorder writes it: flap_bag.segments.SegmentedBag.

Every message of ``src`` (of a type the flap typestore knows) is written, in log-time order with its log time as receive time, into a
new bag of segment files that roll after each trial END (once a sample stamped ``roll_delay_s``
past END arrived) and re-record /rig/description at every segment start: a night as the product
records it, for the tests and benchmarks of the per-segment parallel reduction.
"""
from __future__ import annotations

from pathlib import Path
from typing import Union

from rosbags.rosbag2 import Reader

from flap_bag.contract import CONTRACT_TYPES
from flap_bag.msgdefs import build_typestore
from flap_bag.segments import SegmentedBag
from flap_common import topics


def resegment(src: Union[str, Path], dst: Union[str, Path], roll_delay_s: float = 0.2,
              segment_max_s: float = 1e6, latched_rig: bool = True) -> int:
    """Write ``src`` as a segmented bag at ``dst``; returns the number of segment files.

    ``latched_rig=False`` records /rig/description like any topic (only where ``src`` has it),
    so later segments lack it and cannot be analysed alone.
    """
    store, _ = build_typestore()
    clock = [0]
    with Reader(Path(src)) as reader:
        # the contract topics and what the recorder also records (e.g. /sweep/drift_offsets)
        conns = [c for c in reader.connections if c.topic in CONTRACT_TYPES or c.msgtype in store.types]
        bag = SegmentedBag(Path(dst), store, clock_ns=lambda: clock[0], roll_delay_s=roll_delay_s,
                           segment_max_s=segment_max_s, flush_period_s=1e6)
        for c in conns:
            bag.register(c.topic, c.msgtype, latched=latched_rig and c.topic == topics.RIG_DESCRIPTION)
        first = True
        for conn, log_ns, raw in reader.messages(connections=conns):
            clock[0] = log_ns
            if first:
                bag.open()
                first = False
            bag.write(conn.topic, raw, log_ns)
        bag.close()
    return bag.segment_count
