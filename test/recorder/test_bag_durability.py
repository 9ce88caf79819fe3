"""Durable before done: fsync order before a trial is confirmed, orphaned segments re-listed and
never overwritten, custom_data read back across restarts, recovery durable before the torn
original goes (the recorder's pure core, no ROS)."""
import hashlib
import os
import shutil
from pathlib import Path

import pytest
import yaml

from bagtools import TS, event_cdr, read_bag, wrench_indices
from flap_bag import metadata as bag_metadata
from flap_bag.segments import SegmentedBag, recover
from test_bag_segments import RATE, FakeClock, make_bag, stream


class Killed(BaseException):
    """The process died here (nothing below runs, nothing catches it)."""


def trial(bag, clock, k, trial_id):
    bag.write('/sweep/events', event_cdr(0, trial_id, clock.t))
    k = stream(bag, clock, k, RATE // 2)
    bag.write('/sweep/events', event_cdr(1, trial_id, clock.t))
    return stream(bag, clock, k, RATE // 2)     # past END + roll_delay: the segment closes


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def custom(bag_dir: Path) -> dict:
    return bag_metadata.custom_data(bag_dir)


def test_a_segment_orphaned_between_rename_and_metadata_is_relisted_and_never_overwritten(tmp_path, monkeypatch):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2)
    bag.open()
    k = trial(bag, clock, 0, 't0')                      # run_0.mcap closed and listed
    assert bag.segment_count == 1
    real = SegmentedBag._write_metadata

    def die(self):
        raise Killed()
    monkeypatch.setattr(SegmentedBag, '_write_metadata', die)
    with pytest.raises(Killed):
        trial(bag, clock, k, 't1')                      # run_1.mcap renamed, then the kill
    monkeypatch.setattr(SegmentedBag, '_write_metadata', real)
    orphan = tmp_path / 'run' / 'run_1.mcap'
    assert orphan.exists()
    listed = yaml.safe_load((tmp_path / 'run' / 'metadata.yaml').read_text())
    assert 'run_1.mcap' not in listed['rosbag2_bagfile_information']['relative_file_paths']
    orphan_digest, orphan_msgs = digest(orphan), wrench_indices(read_bag_file(orphan))

    clock.t += 10**12
    again = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2)
    again.open()                                         # the restarted recorder
    assert [f.path for f in again.relisted] == ['run_1.mcap']
    trial(again, clock, 500_000, 't2')
    again.close()
    assert digest(orphan) == orphan_digest, 'the orphaned segment was overwritten'
    info = yaml.safe_load((tmp_path / 'run' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['relative_file_paths'] == ['run_0.mcap', 'run_1.mcap', 'run_2.mcap', 'run_3.mcap']
    whole = wrench_indices(read_bag(tmp_path / 'run'))
    n_before = orphan_msgs[-1] + 1                      # run_0 and the orphan: every sample once
    assert whole[:n_before] == list(range(n_before)) and whole[n_before] == 500_000
    files = {f['path']: f['message_count'] for f in info['files']}
    assert files['run_1.mcap'] == sum(len(v) for v in read_bag_file(orphan).values())
    assert info['message_count'] == sum(files.values())


def read_bag_file(path: Path) -> dict:
    from bagtools import read_segment
    return read_segment(path)


def test_a_bag_killed_before_its_first_metadata_is_listed_on_restart(tmp_path, monkeypatch):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2)
    bag.open()
    monkeypatch.setattr(SegmentedBag, '_write_metadata', lambda self: (_ for _ in ()).throw(Killed()))
    with pytest.raises(Killed):
        trial(bag, clock, 0, 't0')
    monkeypatch.undo()
    assert not (tmp_path / 'run' / 'metadata.yaml').exists()
    again = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2)
    again.open()
    again.close()
    got = wrench_indices(read_bag(tmp_path / 'run'))
    assert got == list(range(len(got))) and len(got) >= RATE // 2 + RATE // 5   # to END + roll_delay


def test_custom_data_survives_restarts_and_recoveries(tmp_path):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2)
    bag.open()
    k = trial(bag, clock, 0, 'before')
    bag.close()
    first = custom(tmp_path / 'run')['flap.whole_trials']
    assert 'sweep/before@' in first

    # a restart, a trial, then a kill -9 with a segment open: recovered at the next start
    bag = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2)
    bag.open()
    k = trial(bag, clock, k, 'middle')
    stream(bag, clock, k, RATE // 3)
    bag.flush()
    del bag                                             # killed: nothing closed
    bag = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2)
    bag.open()
    assert bag.recovered
    recovered = custom(tmp_path / 'run')['flap.recovered']
    trial(bag, clock, 900_000, 'after')
    bag.close()
    data = custom(tmp_path / 'run')
    ids = [w.split('@')[0] for w in data['flap.whole_trials'].split()]
    assert ids == ['sweep/before', 'sweep/middle', 'sweep/after']
    assert recovered and data['flap.recovered'] == recovered


class Spy:
    """Records os.fsync (with the path of the fd), os.replace and the confirmations, in order."""

    def __init__(self, monkeypatch) -> None:
        self.events: list[tuple] = []
        real_fsync, real_replace, real_rmtree = os.fsync, os.replace, shutil.rmtree

        def fsync(fd):
            self.events.append(('fsync', os.readlink(f'/proc/self/fd/{fd}')))
            return real_fsync(fd)

        def replace(src, dst, *a, **k):
            self.events.append(('replace', str(src), str(dst)))
            return real_replace(src, dst, *a, **k)

        def rmtree(path, *a, **k):
            self.events.append(('rmtree', str(path)))
            return real_rmtree(path, *a, **k)
        monkeypatch.setattr(os, 'fsync', fsync)
        monkeypatch.setattr(os, 'replace', replace)
        monkeypatch.setattr(shutil, 'rmtree', rmtree)

    def index(self, *event) -> int:
        for i, e in enumerate(self.events):
            if e[:len(event)] == event:
                return i
        raise AssertionError(f'{event} not in {self.events}')


def test_a_trial_is_confirmed_only_after_file_rename_and_directory_are_on_disk(tmp_path, monkeypatch):
    """The recorder's defaults (fsync on): segment file fsync -> rename -> directory fsync ->
    metadata.yaml fsync -> rename -> directory fsync -> confirmation."""
    clock = FakeClock()
    bag_dir = (tmp_path / 'run').resolve()
    spy = Spy(monkeypatch)
    bag = make_bag(bag_dir, clock, roll_delay_s=0.2,
                   on_trial_closed=lambda t: spy.events.append(('confirm', t.trial_id)))
    bag.open()
    trial(bag, clock, 0, 't0')
    src = str(bag_dir / '.writing' / 'run_0' / 'run_0.mcap')
    dst = str(bag_dir / 'run_0.mcap')
    order = [spy.index('fsync', src), spy.index('replace', src, dst)]
    after = spy.events[order[-1]:]
    order.append(order[-1] + after.index(('fsync', str(bag_dir))))
    meta_tmp = str(bag_dir / 'metadata.yaml.tmp')
    order.append(spy.index('fsync', meta_tmp))
    order.append(spy.index('replace', meta_tmp, str(bag_dir / 'metadata.yaml')))
    after = spy.events[order[-1]:]
    order.append(order[-1] + after.index(('fsync', str(bag_dir))))
    order.append(spy.index('confirm', 't0'))
    assert order == sorted(order), spy.events
    bag.close()


def test_a_recovery_is_on_disk_before_the_torn_original_is_removed(tmp_path, monkeypatch):
    clock = FakeClock()
    bag_dir = (tmp_path / 'run').resolve()
    bag = make_bag(bag_dir, clock)
    bag.open()
    stream(bag, clock, 0, RATE)
    bag.flush()
    del bag                                             # killed with run_0 open
    spy = Spy(monkeypatch)
    assert len(recover(bag_dir, TS)) == 1
    dst = str(bag_dir / 'run_0.mcap')
    repaired = next(e for e in spy.events if e[0] == 'replace' and e[2] == dst)[1]
    i_fsync = spy.index('fsync', repaired)
    i_replace = spy.index('replace', repaired, dst)
    i_dir = i_replace + spy.events[i_replace:].index(('fsync', str(bag_dir)))
    i_gone = spy.index('rmtree', str(bag_dir / '.writing' / 'run_0'))
    assert i_fsync < i_replace < i_dir < i_gone, spy.events
    assert wrench_indices(read_bag(bag_dir)) == list(range(RATE))


def test_a_full_disk_stops_the_recording_and_keeps_the_bag_as_it_was(tmp_path):
    import errno
    clock = FakeClock()
    confirmed, errors = [], []
    bag = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2, on_trial_closed=confirmed.append,
                   on_write_error=errors.append)
    bag.open()
    k = trial(bag, clock, 0, 'kept')
    meta = (tmp_path / 'run' / 'metadata.yaml').read_text()
    bio = bag._writer.storage.bio

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, 'No space left on device', str(tmp_path / 'run'))
    bio.write = full
    bag.write('/sweep/events', event_cdr(0, 'lost', clock.t))
    stream(bag, clock, k, RATE * 2)                        # a flush fails: recording stops
    bag.write('/sweep/events', event_cdr(1, 'lost', clock.t))
    stream(bag, clock, k + RATE * 2, RATE // 2)
    bag.close()
    assert len(errors) == 1 and errors[0].errno == errno.ENOSPC and bag.failed is errors[0]
    assert [t.trial_id for t in confirmed] == ['kept'], 'a trial confirmed after the disk filled'
    assert bag.dropped > 0
    assert (tmp_path / 'run' / 'metadata.yaml').read_text() == meta
    got = wrench_indices(read_bag(tmp_path / 'run'))
    assert got == list(range(len(got))) and len(got) >= RATE // 2 + RATE // 5   # the confirmed trial
    assert (tmp_path / 'run' / '.writing').is_dir(), 'the open segment is left for recovery'
