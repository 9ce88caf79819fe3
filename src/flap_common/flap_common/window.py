"""The trial window rule: n complete wingbeats, i.e. n + 1 wingbeat stamps, inside [START, END].

One inclusivity for everyone (DESIGN.md: "the first n_wingbeats complete wingbeats ... inside
[START, END]"): the window is closed at both ends, so a stamp exactly at START or END is inside.
The sweep closes a flapping window ``window_margin_s`` after its (n + 1)-th stamp; the recorder
rolls a segment once those stamps are in; the offline assembler selects samples and stamps with
the same rule.
"""
from __future__ import annotations

from typing import Any, Iterable

WINDOW_MARGIN_FRACTION = 0.1      # END this fraction of a period after the (n+1)-th wingbeat
WINDOW_MARGIN_MIN_S = 0.02


def wingbeats_needed(n_wingbeats: int) -> int:
    """Wingbeat stamps a flapping window needs: n complete wingbeats lie between n + 1 stamps."""
    return int(n_wingbeats) + 1


def in_window(stamp_ns: int, start_ns: int, end_ns: int) -> bool:
    """True if ``stamp_ns`` lies in the closed window [start_ns, end_ns]."""
    return start_ns <= stamp_ns <= end_ns


def window_mask(t: Any, start_ns: int, end_ns: int) -> Any:
    """The numpy mask of the stamps ``t`` in the closed window [start_ns, end_ns]."""
    return (t >= start_ns) & (t <= end_ns)


def count_in_window(stamps: Iterable[int], start_ns: int, end_ns: int) -> int:
    """How many of ``stamps`` lie in [start_ns, end_ns]."""
    return sum(1 for s in stamps if start_ns <= s <= end_ns)


def window_margin_s(frequency_hz: float) -> float:
    """Margin between the (n+1)-th wingbeat and END, so n complete wingbeats lie inside."""
    if frequency_hz <= 0:
        return 0.0
    return max(WINDOW_MARGIN_MIN_S, WINDOW_MARGIN_FRACTION / frequency_hz)


STOPPED_PREFIX = 'stopped'     # TrialEvent.end_reason of a window its stopping rule ended (issue 27)


def stopped_wingbeats(end_reason: str, end_wingbeats: int) -> int:
    """Whole wingbeats of a window whose END says its stopping rule ended it (end_reason
    'stopped: ...', end_wingbeats n > 0): those n are the window's, not the spec's n_wingbeats.
    0 for any other END (it ran its count; a bag from before the fields existed)."""
    n = int(end_wingbeats or 0)
    return n if n > 0 and str(end_reason or '').startswith(STOPPED_PREFIX) else 0
