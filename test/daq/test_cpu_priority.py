"""flap_common.priority: the DAQ's nice value reaches every thread, is never lowered, and a
refusal is reported rather than raised (issue 23). Each case runs in a child process, so the
test session keeps its own priority."""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import textwrap

import pytest

from flap_common.priority import raise_priority

CHILD = textwrap.dedent('''
    import json, os, sys, threading
    from pathlib import Path
    from flap_common.priority import raise_priority
    if os.geteuid() == 0 and sys.argv[1] == 'unprivileged':
        os.setgid(65534); os.setuid(65534)          # nobody: no CAP_SYS_NICE, RLIMIT_NICE 0
    start = int(sys.argv[2])
    if start:
        os.setpriority(os.PRIO_PROCESS, 0, start)

    def task_nices():
        out = []
        for tid in os.listdir('/proc/self/task'):
            try:                                    # a joined thread may still be listed
                stat = Path(f'/proc/self/task/{tid}/stat').read_text()
            except OSError:                         # (ENOENT, or ESRCH mid-exit)
                continue
            out.append(int(stat.rsplit(')', 1)[1].split()[16]))
        return out

    stop = threading.Event()
    before = [threading.Thread(target=stop.wait, daemon=True) for _ in range(3)]
    try:
        for t in before:
            t.start()
        r = raise_priority(int(sys.argv[3]))
        later = {}
        t = threading.Thread(target=lambda: later.update(nice=os.getpriority(os.PRIO_PROCESS, 0)))
        t.start(); t.join()
        nices = task_nices()
    finally:
        stop.set()                                  # an error must not leave the child hanging
    print(json.dumps({'nice': r.nice, 'error': r.error, 'threads': r.threads,
                      'task_nices': nices, 'later': later['nice']}))
''')


def child(mode: str, start: int, wanted: int) -> dict:
    try:
        out = subprocess.run([sys.executable, '-c', CHILD, mode, str(start), str(wanted)],
                             capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired as exc:     # run() has killed it; show where it hung
        pytest.fail(f'the child did not finish in 60 s; its stderr: {exc.stderr!r}')
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def can_lower_nice() -> bool:
    soft, _ = resource.getrlimit(resource.RLIMIT_NICE)
    return os.geteuid() == 0 or soft > 20


@pytest.mark.skipif(not can_lower_nice(), reason='needs CAP_SYS_NICE or an RLIMIT_NICE above 20')
def test_every_thread_gets_the_nice_value_and_a_later_thread_inherits_it():
    got = child('privileged', 0, -4)
    assert got['error'] == '' and got['nice'] == -4
    assert got['threads'] >= 4 and got['task_nices'] == [-4] * len(got['task_nices'])
    assert got['later'] == -4


@pytest.mark.skipif(not can_lower_nice(), reason='needs CAP_SYS_NICE or an RLIMIT_NICE above 20')
def test_a_higher_priority_is_never_lowered():
    got = child('privileged', -10, -5)
    assert got['error'] == '' and got['nice'] == -10 and set(got['task_nices']) == {-10}


def test_a_refusal_is_reported_with_what_to_do_and_nothing_changes():
    if os.geteuid() != 0 and can_lower_nice():
        pytest.skip('this user may lower its nice value: nothing to refuse')
    got = child('unprivileged', 0, -5)
    assert got['nice'] == 0 and set(got['task_nices']) == {0}
    assert 'could not raise the CPU priority to nice -5' in got['error']
    assert 'limits.conf' in got['error']


def test_a_nice_value_outside_the_kernel_range_is_an_error():
    with pytest.raises(ValueError, match='outside -20..19'):
        raise_priority(-21)
