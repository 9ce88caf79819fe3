"""Free space for the bag: how long the recorder can go on, and a full disk said plainly (pure core).

The recorder samples ``statvfs`` of the bag's filesystem at start and every few seconds while
recording, measures the rate it writes at, and publishes a ``DiskReport`` (on /diagnostics and,
for the sweep, latched on /recorder/disk as a DiagnosticStatus whose values are ``to_values``).
The sweep refuses a plan whose estimated bag size exceeds the free space (``refusal``) and stops
when the recorder reports the disk full.
"""
from __future__ import annotations

import os
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Optional

from flap_common.codes import DiagnosticLevel

OK, WARN, ERROR = DiagnosticLevel.OK, DiagnosticLevel.WARN, DiagnosticLevel.ERROR
ASSUMED_RATE_BPS = 4e9 / 3600      # about 4 GB an hour: 9 kHz /ft/wrench plus the rest
MIN_HISTORY_S = 10.0               # measure the rate over at least this long before trusting it


def human_bytes(n: float) -> str:
    for unit, size in (('GB', 1e9), ('MB', 1e6), ('kB', 1e3)):
        if abs(n) >= size:
            return f'{n / size:.1f} {unit}'
    return f'{n:.0f} B'


def human_duration(seconds: float) -> str:
    return f'{seconds / 3600:.1f} h' if seconds >= 3600 else f'{seconds / 60:.0f} min'


def mount_point(path: os.PathLike | str) -> str:
    """The mount point of the filesystem holding ``path`` (the nearest existing parent)."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    while not os.path.ismount(p) and p != p.parent:
        p = p.parent
    return str(p)


@dataclass
class DiskReport:
    """What the recorder knows of its disk."""
    level: int
    message: str
    bag_path: str
    mount: str
    free_bytes: int
    total_bytes: int
    rate_bps: float           # bytes per second the recorder writes (measured, or assumed)
    rate_measured: bool
    disk_full: bool = False
    written_through_ns: int = 0   # stamp of the newest /ft/wrench sample written (0: none yet)

    @property
    def hours_left(self) -> float:
        return self.free_bytes / self.rate_bps / 3600 if self.rate_bps > 0 else float('inf')

    def to_values(self) -> dict[str, str]:
        return {'bag_path': self.bag_path, 'mount': self.mount, 'free_bytes': str(self.free_bytes),
                'total_bytes': str(self.total_bytes), 'rate_bytes_per_s': f'{self.rate_bps:.0f}',
                'rate_measured': str(self.rate_measured).lower(),
                'hours_left': f'{self.hours_left:.2f}', 'disk_full': str(self.disk_full).lower(),
                'written_through_ns': str(self.written_through_ns)}

    @classmethod
    def from_values(cls, level: int, message: str, values: Mapping[str, str]) -> 'DiskReport':
        """The report a DiagnosticStatus on /recorder/disk carries (missing values: 0)."""
        def num(key: str) -> float:
            try:
                return float(values.get(key, 0))
            except ValueError:
                return 0.0
        return cls(int(level), message, values.get('bag_path', ''), values.get('mount', ''),
                   int(num('free_bytes')), int(num('total_bytes')), num('rate_bytes_per_s'),
                   values.get('rate_measured') == 'true', values.get('disk_full') == 'true',
                   _int(values.get('written_through_ns', '0')))


def _int(text: str) -> int:
    try:
        return int(text)         # not via float: a stamp in ns needs all of its 19 digits
    except ValueError:
        return 0


class DiskWatch:
    """Free space of the bag's filesystem against the recorder's write rate."""

    def __init__(self, bag_path: os.PathLike | str, min_free_hours: float = 1.0,
                 assumed_rate_bps: float = ASSUMED_RATE_BPS,
                 statvfs: Callable[[str], os.statvfs_result] = os.statvfs,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.bag_path = str(bag_path)
        self.mount = mount_point(bag_path)
        self.min_free_hours = float(min_free_hours)
        self.assumed_rate_bps = float(assumed_rate_bps)
        self._statvfs, self._clock = statvfs, clock
        self._history: deque[tuple[float, int]] = deque()
        self.full_error = ''           # set once a write failed for want of space

    def free(self) -> tuple[int, int]:
        """(free bytes for an unprivileged writer, total bytes) of the bag's filesystem."""
        st = self._statvfs(self.mount if not Path(self.bag_path).exists() else self.bag_path)
        return st.f_bavail * st.f_frsize, st.f_blocks * st.f_frsize

    def rate(self, bytes_written: Optional[int]) -> tuple[float, bool]:
        """The write rate over the last minute (bytes/s, measured?), ``assumed_rate_bps``
        until ``MIN_HISTORY_S`` of history."""
        now = self._clock()
        if bytes_written is not None:
            self._history.append((now, int(bytes_written)))
            while len(self._history) > 2 and now - self._history[1][0] >= 60.0:
                self._history.popleft()
        if len(self._history) >= 2:
            (t0, b0), (t1, b1) = self._history[0], self._history[-1]
            if t1 - t0 >= MIN_HISTORY_S:
                return max(0.0, (b1 - b0) / (t1 - t0)), True
        return self.assumed_rate_bps, False

    def report(self, bytes_written: Optional[int] = None) -> DiskReport:
        free, total = self.free()
        rate, measured = self.rate(bytes_written)
        r = DiskReport(OK, '', self.bag_path, self.mount, free, total, rate, measured)
        where = f'{self.mount} (bag {self.bag_path})'
        if self.full_error:
            r.level, r.disk_full = ERROR, True
            r.message = (f'DISK FULL: recording stopped, {self.full_error}; {human_bytes(free)} free '
                         f'on {where}. The bag holds every trial confirmed before; free space (or '
                         'choose another disk), restart the recorder on the same bag_path (it '
                         'recovers the open segment), then rerun the sweep with resume')
        elif r.hours_left < self.min_free_hours:
            r.level = WARN
            r.message = (f'{human_bytes(free)} free on {where}: {r.hours_left * 60:.0f} min of '
                         f'recording left at {human_bytes(rate * 3600)}/h (less than '
                         f'min_free_hours {self.min_free_hours:g} h)')
        else:
            r.message = (f'{human_bytes(free)} free on {where}: {r.hours_left:.1f} h of recording '
                         f'at {human_bytes(rate * 3600)}/h')
        return r


def refusal(report: Optional[DiskReport], plan_s: float) -> Optional[str]:
    """Why a sweep of ``plan_s`` seconds cannot start on the recorder's disk (None: it can)."""
    if report is None:
        return None
    if report.disk_full:
        return f'the recorder cannot write: {report.message}'
    need = report.rate_bps * plan_s
    if need > report.free_bytes:
        return (f'the bag needs about {human_bytes(need)} for this plan ({human_duration(plan_s)} at '
                f'{human_bytes(report.rate_bps * 3600)}/h) but only {human_bytes(report.free_bytes)} '
                f'are free on {report.mount} (bag {report.bag_path}): free space, record to another '
                'disk (recorder bag_path) or split the plan; nothing was moved')
    return None


def report_from_msg(msg) -> DiskReport:
    """The DiskReport of a diagnostic_msgs/DiagnosticStatus received on /recorder/disk."""
    level = msg.level[0] if isinstance(msg.level, (bytes, bytearray)) else int(msg.level)
    return DiskReport.from_values(level, msg.message, {kv.key: kv.value for kv in msg.values})
