"""One lease holder for the actuators: only its heartbeats renew the watchdog.

Anyone on the network can publish on /motor/heartbeat. Before, any message renewed the lease,
so a stranger (or a second, forgotten client) could keep the wings and the fan going after the
sweep that commanded them had died. Now a heartbeat names its holder in ``header.frame_id``
(``<node>#<token>``, flap_motor.ros.lease.holder_id); the first heartbeat while the lease is
free takes it, the holder's renew it, and any other identity is refused and counted. The lease
is free again once its holder has been silent for ``timeout_ns`` (by then the watchdog has
stopped what it was holding). The heartbeat that takes the lease does not renew the watchdog:
a newcomer cannot keep alive the wings of a holder that died. A holder's stamps must not go
backwards (a replay of its old heartbeats is refused). Times are int nanoseconds.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass
class LeaseHolder:
    timeout_ns: int
    holder: str = ''
    refused: int = 0                   # heartbeats refused since start
    refused_from: dict[str, int] = field(default_factory=dict)
    last_refusal: str = ''
    _last_ns: Optional[int] = None     # node time of the holder's last heartbeat
    _last_stamp: int = 0

    def free(self, now_ns: int) -> bool:
        return not self.holder or self._last_ns is None or now_ns - self._last_ns > self.timeout_ns

    def offer(self, holder_id: str, stamp_ns: int, now_ns: int) -> tuple[bool, str]:
        """A heartbeat from ``holder_id`` stamped ``stamp_ns``, received at ``now_ns``.
        Returns (renews the watchdog, what happened: '' for a plain renewal)."""
        if not holder_id:
            return self._refuse('(no id)', 'a heartbeat without its holder\'s id in header.frame_id '
                                           'was refused (flap_motor.ros.lease.MotorLease sets it)')
        if holder_id == self.holder and not self.free(now_ns):
            if stamp_ns < self._last_stamp:
                return self._refuse(holder_id, f'a heartbeat of {holder_id} stamped before its previous '
                                               'one was refused (a replay?)')
            self._last_ns, self._last_stamp = now_ns, stamp_ns
            return True, ''
        if self.free(now_ns):
            previous, self.holder = self.holder, holder_id
            self._last_ns, self._last_stamp = now_ns, stamp_ns
            return False, (f'lease taken by {holder_id}' + (f' (after {previous} fell silent)' if previous else ''))
        return self._refuse(holder_id, f'a heartbeat of {holder_id} was refused: the lease is held by '
                                       f'{self.holder} (one client at a time; a second sweep, a stranger?)')

    def _refuse(self, who: str, why: str) -> tuple[bool, str]:
        self.refused += 1
        self.refused_from[who] = self.refused_from.get(who, 0) + 1
        self.last_refusal = why
        return False, why
