"""The Galil's 32-bit position registers, unwrapped.

TD, RP and TP hold signed 32-bit integers ("Integer values range from -2,147,483,648 to
2,147,483,647", command reference): at the lab's 51200 counts per wingbeat they wrap after
41,943 wingbeats (2.3 h of flapping at 5 Hz). Since 2^32 is not a multiple of 51200, reading the
register as it is would shift every later phase by 4096 counts (28.8 deg); unwrapped, the
position runs straight through.
"""
from __future__ import annotations

from typing import Optional

SPAN = 1 << 32
HALF = 1 << 31


def wrap32(value: float) -> int:
    """``value`` as the controller's signed 32-bit register holds it."""
    return ((int(round(value)) + HALF) % SPAN) - HALF


class Unwrap32:
    """Successive readings of one 32-bit register as a continuous count.

    Valid while the register moves less than 2^31 counts between two readings (at 6e6 steps/s,
    the stepper maximum, that is 358 s).
    """

    def __init__(self) -> None:
        self._raw: Optional[int] = None
        self.value = 0

    def __call__(self, raw: float) -> int:
        r = int(round(raw))
        if self._raw is None:
            self.value = r
        else:
            self.value += wrap32(r - self._raw)
        self._raw = r
        return self.value

    def redefine(self, raw: float) -> None:
        """The register was set (``DP``): continue from ``raw``."""
        self._raw = None
        self(raw)
