"""CPU priority of a process that must not be starved (the DAQ, the recorder): its nice value, for every thread.

On a lab PC of two or four cores a viewer that wakes up with a backlog (a resumed
``ros2 topic echo``, PlotJuggler at 9 kHz) takes a whole core; at equal priority the scheduler
shares the cores evenly and the acquisition falls behind. A lower nice value gives the process a
larger share (nice -5: about 3x a nice-0 process under CFS) without the risks of a real-time
class. Linux keeps a nice value per thread, so every thread is set, and threads started later
inherit it from their creator.

Lowering the nice value needs CAP_SYS_NICE or an RLIMIT_NICE that allows it (limits.conf
``@flap - nice -5``); without either the process keeps its priority and the caller reports it.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

NICE_MIN, NICE_MAX = -20, 19


@dataclass(frozen=True)
class PriorityResult:
    """What ``raise_priority`` did: the nice value asked for and the one the process has."""
    wanted: int
    nice: int
    threads: int
    error: str = ''              # '' = applied (or already at least as high)

    @property
    def ok(self) -> bool:
        return not self.error


def _thread_ids() -> list[int]:
    try:
        return [int(p.name) for p in Path('/proc/self/task').iterdir()]
    except OSError:               # no /proc: this thread only
        return [0]


def raise_priority(nice: int) -> PriorityResult:
    """Set the nice value of every thread of this process to ``nice`` unless already lower.

    Never lowers a thread's priority. A refusal (EPERM) is not raised: it comes back in
    ``PriorityResult.error`` with what to do about it.
    """
    if not NICE_MIN <= nice <= NICE_MAX:
        raise ValueError(f'nice {nice} is outside {NICE_MIN}..{NICE_MAX}')
    current = os.getpriority(os.PRIO_PROCESS, 0)
    tids = _thread_ids()
    if current <= nice:
        return PriorityResult(nice, current, len(tids))
    try:
        for tid in tids:
            try:
                if os.getpriority(os.PRIO_PROCESS, tid) > nice:
                    os.setpriority(os.PRIO_PROCESS, tid, nice)
            except ProcessLookupError:      # the thread ended meanwhile
                continue
    except PermissionError as exc:
        return PriorityResult(nice, os.getpriority(os.PRIO_PROCESS, 0), len(tids),
                              f'could not raise the CPU priority to nice {nice} ({exc.strerror}): '
                              f'grant it (limits.conf "<user> - nice {nice}", or CAP_SYS_NICE), '
                              'or keep viewers off this machine')
    return PriorityResult(nice, os.getpriority(os.PRIO_PROCESS, 0), len(tids))
