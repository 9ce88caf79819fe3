"""A full disk is a clean stop: the whole sim graph with the bag on a small tmpfs.

1. The disk holds less than the plan's estimated bag: the sweep is refused up front, with both
   numbers, and nothing moves.
   The recorder is restarted on its bag (it may have filled the rest itself meanwhile).
2. The disk fills mid-sweep (a filler file eats the rest after the first confirmed trial): the
   recorder says so on /diagnostics and /recorder/disk, the sweep stops within that trial naming
   the disk and its free space, the rig comes to rest, the journal parses, and the bag reads
   (rosbags and flap-analyze) up to the last confirmed trial.
"""
from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rosproc import wait_for

pytest.importorskip('rclpy')
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'faults'))

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402

from flap_common.ros import qos  # noqa: E402
from flap_msgs.msg import TrialEvent  # noqa: E402
from faultrig import PLAN, FaultRig  # noqa: E402

DISK_MB = 48


@pytest.fixture
def small_disk(tmp_path):
    mnt = tmp_path / 'disk'
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip('mounting a size-limited tmpfs needs root')
    proc = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={DISK_MB}m', 'tmpfs', str(mnt)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here ({proc.stderr.strip()})')
    try:
        yield mnt
    finally:
        if subprocess.run(['umount', str(mnt)], capture_output=True).returncode != 0:
            subprocess.run(['umount', '-l', str(mnt)], capture_output=True)


def free_bytes(path: Path) -> int:
    st = os.statvfs(path)
    return st.f_bavail * st.f_frsize


def fill(path: Path, leave: int = 0) -> None:
    """Write ``path`` until only ``leave`` bytes are free (0: until ENOSPC)."""
    block = b'\0' * (1 << 16)
    with open(path, 'wb', buffering=0) as fh:      # unbuffered: ENOSPC comes from write, here
        try:
            while True:
                room = free_bytes(path.parent) - leave
                if leave and room <= 0:
                    break
                fh.write(block if not leave else block[:min(len(block), room)])
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def test_a_full_disk_refuses_or_stops_the_sweep_cleanly(tmp_path, small_disk):
    rig = FaultRig(tmp_path / 'rig')
    bag = small_disk / 'bag'
    rig.specs['recorder'][2]['bag_path'] = str(bag)
    rig.specs['daq'][2]['sample_rate_hz'] = 300.0      # light on a shared 2-core machine
    filler = small_disk / 'filler'
    with rig:
        probe = rig.probe
        disk = probe.collect(DiagnosticStatus, '/recorder/disk', qos.LATCHED)
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        confirmed = probe.collect(TrialEvent, '/recorder/trials', qos.LATCHED)
        wait_for(lambda: disk and disk[-1].values, 60, '/recorder/disk')

        # 1. less room than the plan's bag: refused up front, both numbers named
        fill(filler, leave=1_500_000)     # ~40 s of recording; the 12-angle plan needs far more
        wait_for(lambda: int(dict((kv.key, kv.value) for kv in disk[-1].values)['free_bytes']) < 1_600_000,
                 30, '/recorder/disk to see the filler')
        big = tmp_path / 'rig' / 'big.yaml'
        big.write_text(PLAN.format(name='big').replace(
            'angles_deg: [-4, 0, 4]', 'angles_deg: [-10, -8, -6, -4, -2, 0, 2, 4, 6, 8, 10, 12]'))
        proc = rig.flap_sweep(big)
        assert rig.finish(proc, timeout=120) != 0
        out = rig.output(proc)
        assert 'the bag needs about' in out and 'are free on' in out and str(small_disk) in out, out
        assert 'nothing was moved' in out
        filler.unlink()
        # the recorder may have filled the rest meanwhile and stopped: restart it on its bag, as
        # its DISK FULL message tells the operator (it recovers the open segment)
        rig.procs.pop('recorder').stop(timeout=30)
        n_reports = len(disk)
        rig.start('recorder')
        assert not (tmp_path / 'rig' / 'big.journal.jsonl').exists(), 'refused, yet a journal was begun'

        # 2. room for the plan, then the disk fills after the first confirmed trial
        plan = rig.plan_file('full')
        wait_for(lambda: len(disk) > n_reports and int(dict(
            (kv.key, kv.value) for kv in disk[-1].values)['free_bytes']) > 10_000_000, 30,
            '/recorder/disk to see the room')
        proc = rig.flap_sweep(plan)
        journal = tmp_path / 'rig' / 'full.journal.jsonl'

        def completed() -> bool:
            from flap_sweep.journal import read_journal
            return any(r['event'] == 'trial_completed' for r in read_journal(journal)[0])
        wait_for(lambda: completed() or proc.poll() is not None, 180, 'the first completed trial')
        assert confirmed and completed(), rig.output(proc) + rig.logs()
        fill(filler)
        assert rig.finish(proc, timeout=180) != 0
        out = rig.output(proc)
        assert 'DISK FULL' in out and str(small_disk) in out and 'free on' in out, out
        rig.at_rest()
        full = [st for d in list(diags) for st in d.status
                if st.name.endswith('recorder_node: disk') and st.level == DiagnosticStatus.ERROR]
        assert full and 'DISK FULL' in full[-1].message
        records = rig.journal('full')                    # parses, no torn line
        assert records[-1]['event'] == 'sweep_finished' and not records[-1]['success']
        assert 'DISK FULL' in records[-1]['message']
        done = [r['trial_id'] for r in records if r['event'] == 'trial_completed']
        assert 1 <= len(done) < 3, 'the sweep went on past the full disk'
        later = [r for r in records if r['event'] == 'trial_started'][len(done) + 1:]
        assert not later, 'a trial was started after the disk was full'
        got = {e.spec.trial_id for e in confirmed}
        assert set(done) <= got

    # the bag reads up to the last confirmed trial (the torn segment stays for recovery)
    filler.unlink()
    res = tmp_path / 'res'
    proc = subprocess.run([sys.executable, '-m', 'flap_analysis.cli.analyze', str(bag), '--out', str(res),
                           '--no-figures'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=300)
    assert (res / 'trials.csv').exists(), proc.stdout
    analysed = (res / 'trials.csv').read_text()
    for trial_id in done:
        assert trial_id in analysed, proc.stdout
