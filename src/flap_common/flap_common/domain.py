"""Claim a ROS domain of one's own on this machine (tests, demos) with an flock."""
from __future__ import annotations

import fcntl
import os
from typing import IO, Optional

_held: list[IO] = []   # lock files stay open (and locked) until the process exits


def claim_domain(first: int, count: int, start: Optional[int] = None) -> Optional[int]:
    """Lock and return a free domain id in [first, first + count), or None when all are taken.

    ``start`` picks where to begin looking (default: spread by pid). The claim lasts until the
    process exits, so concurrent test sessions and demos never share a graph.
    """
    offset = (os.getpid() if start is None else start) % count
    for i in range(count):
        domain = first + (offset + i) % count
        fh = open(f'/tmp/flap-ros-domain-{domain}.lock', 'a')
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        _held.append(fh)
        return domain
    return None
