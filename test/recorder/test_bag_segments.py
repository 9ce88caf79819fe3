"""The recorder's pure core: segment rolling, latched re-recording, metadata, recovery (no ROS)."""
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from bagtools import TS, read_bag, read_segment, wrench_cdr, event_cdr, rig_cdr, wrench_indices
from flap_bag.segments import BagError, SegmentedBag, recover

RATE = 1000           # samples per second of fake time (the logic is time based)
DT = 10**9 // RATE


class FakeClock:
    def __init__(self) -> None:
        self.t = 1_800_000_000 * 10**9

    def __call__(self) -> int:
        return self.t


def make_bag(path: Path, clock: FakeClock, **kw) -> SegmentedBag:
    bag = SegmentedBag(path, TS, clock_ns=clock, **kw)
    bag.register('/ft/wrench', 'geometry_msgs/msg/WrenchStamped')
    bag.register('/sweep/events', 'flap_msgs/msg/TrialEvent')
    bag.register('/rig/description', 'flap_msgs/msg/RigDescription', latched=True)
    return bag


def wingbeat_bag(path: Path, clock: FakeClock, got: list, **kw) -> SegmentedBag:
    """An open bag that also records /motor/wingbeat and reports confirmed trials into ``got``."""
    bag = make_bag(path, clock, on_trial_closed=got.append, **kw)
    bag.register('/motor/wingbeat', 'flap_msgs/msg/Wingbeat')
    bag.open()
    return bag


def stream(bag: SegmentedBag, clock: FakeClock, first: int, n: int, lag_ns: int = 0) -> int:
    """Samples first..first+n-1, one per DT, each stamped ``lag_ns`` before its arrival."""
    for k in range(first, first + n):
        clock.t += DT
        bag.write('/ft/wrench', wrench_cdr(k, clock.t - lag_ns))
    return first + n


def test_segments_split_at_trial_end_not_inside_and_each_is_self_contained(tmp_path):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'run', clock, segment_max_s=2.0, roll_delay_s=0.5)
    bag.open()
    bag.write('/rig/description', rig_cdr())
    k = stream(bag, clock, 0, RATE)                 # 1 s idle
    bag.write('/sweep/events', event_cdr(0, 't0', clock.t))  # START
    k = stream(bag, clock, k, RATE * 5)             # 5 s trial: longer than segment_max_s
    assert bag.segment_count == 0, 'a trial window must never be split'
    bag.write('/sweep/events', event_cdr(1, 't0', clock.t))  # END
    k = stream(bag, clock, k, RATE * 4 // 9)        # < roll_delay: still the trial's segment
    assert bag.segment_count == 0
    k = stream(bag, clock, k, RATE // 9)            # passes END + 0.5 s
    assert bag.segment_count == 1
    k = stream(bag, clock, k, RATE * 5)             # 5 s idle: rolls every 2 s
    assert bag.segment_count == 3
    bag.close()

    whole = read_bag(tmp_path / 'run')
    assert wrench_indices(whole) == list(range(k)), 'every sample once, in order'
    files = sorted(tmp_path.joinpath('run').glob('*.mcap'))
    assert [f.name for f in files] == [f'run_{i}.mcap' for i in range(4)]
    first = read_segment(files[0])
    assert [m.event for _, m in first['/sweep/events']] == [0, 1], 'START and END in one file'
    ends = [t for t, m in first['/sweep/events'] if m.event == 1]
    assert max(t for t, _ in first['/ft/wrench']) >= ends[0] + int(0.5e9) - DT
    for f in files:
        seg = read_segment(f)
        assert len(seg['/rig/description']) == 1, f'{f.name} lacks the latched rig description'
    assert len(whole['/rig/description']) == 4

    meta = (tmp_path / 'run' / 'metadata.yaml').read_text()
    assert 'relative_file_paths' in meta and 'run_3.mcap' in meta
    assert not (tmp_path / 'run' / '.writing').exists()


def test_metadata_counts_and_type_hashes_match_rosidl(tmp_path):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'b', clock, segment_max_s=1.0)
    bag.open()
    bag.write('/rig/description', rig_cdr())
    stream(bag, clock, 0, RATE * 2 + RATE // 2)
    bag.close()
    import yaml
    info = yaml.safe_load((tmp_path / 'b' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']}
    assert counts['/ft/wrench'] == RATE * 2 + RATE // 2
    assert counts['/rig/description'] == len(info['relative_file_paths']) == 3
    assert info['message_count'] == sum(f['message_count'] for f in info['files']) == RATE * 2 + RATE // 2 + 3
    # the hash rosidl generated for flap_msgs at build time, independent of rosbags
    rosidl = next(Path(p) / 'share/flap_msgs/msg/RigDescription.json'
                  for p in os.environ['AMENT_PREFIX_PATH'].split(':')
                  if (Path(p) / 'share/flap_msgs/msg/RigDescription.json').exists())
    expected = json.loads(rosidl.read_text())['type_hashes'][0]['hash_string']
    hashes = {t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
              for t in info['topics_with_message_count']}
    assert hashes['/rig/description'] == expected


CRASHER = textwrap.dedent('''
    import os, signal, sys
    sys.path.insert(0, {testdir!r})
    from pathlib import Path
    from bagtools import TS, wrench_cdr, rig_cdr
    from flap_bag.segments import SegmentedBag
    clock = [1_800_000_000 * 10**9]
    bag = SegmentedBag(Path(sys.argv[1]), TS, clock_ns=lambda: clock[0], storage=sys.argv[2],
                       segment_max_s=2.0, flush_period_s=0.5)
    bag.register('/ft/wrench', 'geometry_msgs/msg/WrenchStamped')
    bag.register('/rig/description', 'flap_msgs/msg/RigDescription', latched=True)
    bag.open()
    bag.write('/rig/description', rig_cdr())
    for k in range(int(sys.argv[3])):
        clock[0] += 111_111
        bag.write('/ft/wrench', wrench_cdr(k))
    print(bag.flushed_counts.get('/ft/wrench', 0), flush=True)   # what it says is on disk
    os.kill(os.getpid(), signal.SIGKILL)
''')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_kill9_mid_segment_loses_at_most_one_flush_period(tmp_path, storage):
    script = tmp_path / 'crash.py'
    script.write_text(CRASHER.format(testdir=str(Path(__file__).parent)))
    n = 9000 * 3 + 4321             # 3.48 s of samples: two closed segments + a torn one
    proc = subprocess.run([sys.executable, str(script), str(tmp_path / 'c'), storage, str(n)],
                          capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    said_on_disk = int(proc.stdout.split()[-1])
    assert n - said_on_disk <= 4500 + 1
    bag = tmp_path / 'c'
    before = wrench_indices(read_bag(bag))          # readable as is: closed segments only
    assert before == list(range(len(before))) and len(before) >= 9000 * 2 - 2
    recovered = recover(bag, TS)
    assert len(recovered) == 1
    after = wrench_indices(read_bag(bag))
    assert after == list(range(len(after))), 'recovered data is contiguous from the start'
    assert n - len(after) <= 4500 + 1, f'lost {n - len(after)} samples, more than 0.5 s'
    assert len(after) >= said_on_disk, 'recovery lost samples the bag had reported on disk'
    assert not (bag / '.writing').exists()


@pytest.mark.parametrize('head', [b'', b'\x89MC'])
def test_a_segment_killed_before_its_header_reached_disk_holds_nothing_and_recovers(tmp_path, head):
    """kill -9 right after a roll: the new segment's file is empty or torn inside the magic."""
    clock = FakeClock()
    bag = make_bag(tmp_path / 'b', clock, segment_max_s=1.0)
    bag.open()
    stream(bag, clock, 0, 500)
    bag.roll()                                       # b_0 closed, b_1 open
    partial = tmp_path / 'b' / '.writing' / 'b_1' / 'b_1.mcap'
    partial.write_bytes(head)                        # what the disk had at the kill
    assert recover(tmp_path / 'b', TS) == []
    assert wrench_indices(read_bag(tmp_path / 'b')) == list(range(500))
    assert not (tmp_path / 'b' / '.writing').exists()


def test_a_foreign_file_in_an_open_segment_is_refused_and_kept(tmp_path):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'b', clock, segment_max_s=1.0)
    bag.open()
    stream(bag, clock, 0, 10)
    bag.roll()
    partial = tmp_path / 'b' / '.writing' / 'b_1' / 'b_1.mcap'
    partial.write_bytes(b'not a bag at all')
    with pytest.raises(ValueError, match='not an MCAP file'):
        recover(tmp_path / 'b', TS)
    assert partial.read_bytes() == b'not a bag at all'


def test_torn_tail_is_dropped_and_the_rest_recovered(tmp_path):
    script = tmp_path / 'crash.py'
    script.write_text(CRASHER.format(testdir=str(Path(__file__).parent)))
    subprocess.run([sys.executable, str(script), str(tmp_path / 'c'), 'mcap', str(9000 + 9000)])
    partial = next((tmp_path / 'c' / '.writing').glob('*/*.mcap'))
    size = partial.stat().st_size
    with open(partial, 'r+b') as fh:           # tear the last record in half
        fh.truncate(size - 1000)
    recover(tmp_path / 'c', TS)
    got = wrench_indices(read_bag(tmp_path / 'c'))
    assert got == list(range(len(got))) and 9000 * 2 - 9000 <= len(got) < 18000


def test_resume_recovers_then_appends_new_segments(tmp_path):
    script = tmp_path / 'crash.py'
    script.write_text(CRASHER.format(testdir=str(Path(__file__).parent)))
    subprocess.run([sys.executable, str(script), str(tmp_path / 'c'), 'mcap', str(9000 * 3)])
    clock = FakeClock()
    clock.t += 10**12
    bag = make_bag(tmp_path / 'c', clock)
    bag.open()
    assert len(bag.recovered) == 1
    stream(bag, clock, 100_000, 100)
    bag.close()
    got = wrench_indices(read_bag(tmp_path / 'c'))
    assert got[-100:] == list(range(100_000, 100_100))
    assert got[:-100] == list(range(len(got) - 100))
    names = sorted(p.name for p in (tmp_path / 'c').glob('*.mcap'))
    assert names == ['c_0.mcap', 'c_1.mcap', 'c_2.mcap']   # closed, recovered, new


def test_bad_inputs_are_refused_with_a_reason(tmp_path):
    with pytest.raises(BagError, match='storage'):
        SegmentedBag(tmp_path / 'x', TS, storage='rosbag1')
    with pytest.raises(BagError, match='segment_max_s'):
        SegmentedBag(tmp_path / 'x', TS, segment_max_s=0)
    (tmp_path / 'file').write_text('x')
    with pytest.raises(BagError, match='not a directory'):
        SegmentedBag(tmp_path / 'file', TS).open()
    (tmp_path / 'home').mkdir()
    (tmp_path / 'home' / 'notes.txt').write_text('precious')
    with pytest.raises(BagError, match='is not a bag'):
        SegmentedBag(tmp_path / 'home', TS).open()
    bag = SegmentedBag(tmp_path / 'y', TS)
    with pytest.raises(BagError, match='not in the typestore'):
        bag.register('/x', 'nope_msgs/msg/Nope')
    bag.register('/ft/wrench', 'geometry_msgs/msg/WrenchStamped')
    bag.open()
    with pytest.raises(BagError, match='not registered'):
        bag.write('/other', b'')
    bag.write('/ft/wrench', wrench_cdr(0))
    bag.close()
    mcap_bag = tmp_path / 'y'
    with pytest.raises(BagError, match='holds mcap segments'):
        sq = SegmentedBag(mcap_bag, TS, storage='sqlite3')
        sq.open()


def test_a_trial_segment_waits_for_samples_that_lag_the_end_event(tmp_path):
    """Under load /ft/wrench can trail /sweep/events by seconds: the trial's segment must
    still hold every sample stamped inside the window."""
    clock = FakeClock()
    bag = make_bag(tmp_path / 'lag', clock, segment_max_s=60.0, roll_delay_s=0.2,
                   roll_timeout_s=10.0)
    bag.open()
    lag = 3 * 10**9                                  # samples arrive 3 s after their stamp
    k = stream(bag, clock, 0, RATE * 4, lag_ns=lag)
    start = clock.t - lag // 2
    bag.write('/sweep/events', event_cdr(0, 't0', start))
    k = stream(bag, clock, k, RATE, lag_ns=lag)
    end = clock.t
    bag.write('/sweep/events', event_cdr(1, 't0', end))
    k = stream(bag, clock, k, RATE * 3, lag_ns=lag)  # stamps reach END only now
    assert bag.segment_count == 0, 'rolled before the lagging samples of the window arrived'
    k = stream(bag, clock, k, RATE // 4, lag_ns=lag)  # ... and END + 0.2 s
    assert bag.segment_count == 1
    bag.close()
    first = read_segment(tmp_path / 'lag' / 'lag_0.mcap')
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in first['/ft/wrench']]
    assert max(stamps) >= end + int(0.2e9) - DT
    in_window = [s for s in stamps if start <= s <= end]
    assert len(in_window) >= (end - start) // DT


def test_a_trial_segment_closes_after_the_timeout_if_samples_stop(tmp_path):
    clock = FakeClock()
    bag = make_bag(tmp_path / 'stop', clock, roll_delay_s=0.2, roll_timeout_s=2.0)
    bag.open()
    bag.write('/sweep/events', event_cdr(0, 't0', clock.t))
    stream(bag, clock, 0, RATE)
    bag.write('/sweep/events', event_cdr(1, 't0', clock.t + 10**9))  # stamps never reach it
    clock.t += int(1.9e9)
    bag.tick()
    assert bag.segment_count == 0
    clock.t += int(0.2e9)
    bag.tick()
    assert bag.segment_count == 1
    bag.close()


def test_recover_command_line(tmp_path):
    script = tmp_path / 'crash.py'
    script.write_text(CRASHER.format(testdir=str(Path(__file__).parent)))
    subprocess.run([sys.executable, str(script), str(tmp_path / 'c'), 'mcap', str(9000 + 5000)])
    cmd = [sys.executable, '-m', 'flap_bag.segments', 'recover', str(tmp_path / 'c')]
    out = subprocess.run(cmd, capture_output=True, text=True)
    assert out.returncode == 0 and 'recovered 1 segment(s)' in out.stdout, out
    assert 'c_0.mcap' in out.stdout     # 1.6 s of samples: still the first segment
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert 'recovered 0 segment(s)' in again.stdout
    bad = subprocess.run(cmd[:-1] + [str(tmp_path / 'nope')], capture_output=True, text=True)
    assert bad.returncode == 2 and 'not a bag directory' in bad.stderr


def test_a_trial_is_confirmed_only_when_its_segment_holds_it_whole(tmp_path):
    """START, END and gap-free samples in a closed segment: confirmed (callback + metadata);
    a trial with a hole in its samples, one whose START the bag never saw (recorder restarted)
    and an aborted one: never."""
    clock = FakeClock()
    got = []
    bag = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2, on_trial_closed=got.append)
    bag.open()
    k = stream(bag, clock, 0, RATE // 2)
    # whole
    start = clock.t
    bag.write('/sweep/events', event_cdr(0, 'whole', start))
    k = stream(bag, clock, k, RATE)
    end = clock.t
    bag.write('/sweep/events', event_cdr(1, 'whole', end))
    assert got == []                                   # not before its segment is closed
    k = stream(bag, clock, k, RATE // 2)
    assert [(t.trial_id, t.start_ns, t.end_ns) for t in got] == [('whole', start, end)]
    assert got[0].segment == 'run_0.mcap' and got[0].n_samples >= RATE
    assert TS.deserialize_cdr(got[0].event, 'flap_msgs/msg/TrialEvent').spec.trial_id == 'whole'
    # a hole of 0.3 s in the samples (a stalled or killed DAQ)
    bag.write('/sweep/events', event_cdr(0, 'holed', clock.t))
    k = stream(bag, clock, k, RATE // 4)
    clock.t += 3 * RATE // 10 * DT                     # nothing arrives for 0.3 s
    k = stream(bag, clock, k + 300, RATE // 4)
    bag.write('/sweep/events', event_cdr(1, 'holed', clock.t))
    k = stream(bag, clock, k, RATE // 2)
    # the recorder came up after START: END alone
    bag.write('/sweep/events', event_cdr(1, 'no-start', clock.t))
    k = stream(bag, clock, k, RATE // 2)
    # aborted after END (the sweep's own check failed)
    bag.write('/sweep/events', event_cdr(0, 'aborted', clock.t))
    k = stream(bag, clock, k, RATE // 4)
    bag.write('/sweep/events', event_cdr(1, 'aborted', clock.t))
    bag.write('/sweep/events', event_cdr(2, 'aborted', clock.t))
    k = stream(bag, clock, k, RATE // 2)
    bag.close()
    assert [t.trial_id for t in got] == ['whole']
    meta = (tmp_path / 'run' / 'metadata.yaml').read_text()
    assert f'sweep/whole@{end}' in meta and 'holed' not in meta


def _flapping_event(event: int, trial_id: str, stamp_ns: int, n_wingbeats: int, end_reason: str = '',
                    end_wingbeats: int = 0) -> bytes:
    t = TS.types
    spec = t['flap_msgs/msg/TrialSpec'](trial_id, 'full', True, 4.0, 4.0, 0.0, n_wingbeats, 0.0, 0.0, 0.0, 0, 0)
    msg = t['flap_msgs/msg/TrialEvent'](t['std_msgs/msg/Header'](
        t['builtin_interfaces/msg/Time'](stamp_ns // 10**9, stamp_ns % 10**9), ''), event, 'sweep', spec,
        end_reason, end_wingbeats)
    return bytes(TS.serialize_cdr(msg, 'flap_msgs/msg/TrialEvent'))


def _wingbeat_cdr(index: int, stamp_ns: int) -> bytes:
    t = TS.types
    msg = t['flap_msgs/msg/Wingbeat'](t['std_msgs/msg/Header'](
        t['builtin_interfaces/msg/Time'](stamp_ns // 10**9, stamp_ns % 10**9), 'wingbeat_motor'), index, 0.25)
    return bytes(TS.serialize_cdr(msg, 'flap_msgs/msg/Wingbeat'))


def test_a_flapping_trial_rolls_only_once_its_wingbeats_are_in_and_without_them_is_not_whole(tmp_path):
    """A stalled recorder can get a window's wingbeats seconds after its samples (the reliable
    repair of a stopped reader): the segment waits for the n + 1 wingbeat stamps inside the
    window (roll_timeout_s at most); a window whose wingbeats never came is not confirmed."""
    clock = FakeClock()
    got = []
    bag = wingbeat_bag(tmp_path / 'run', clock, got, roll_delay_s=0.2, roll_timeout_s=3.0)
    k = stream(bag, clock, 0, RATE // 2)
    start = clock.t
    bag.write('/sweep/events', _flapping_event(0, 'late-beats', start, 3))
    beats = [start + i * RATE // 4 * DT + DT for i in range(4)]     # 4 stamps at 4 Hz inside
    k = stream(bag, clock, k, RATE)
    end = clock.t
    bag.write('/sweep/events', _flapping_event(1, 'late-beats', end, 3))
    k = stream(bag, clock, k, RATE // 2)                            # samples past END + 0.2 s
    assert bag.segment_count == 0 and got == [], 'rolled without the wingbeats'
    for i, stamp in enumerate(beats[:3]):
        bag.write('/motor/wingbeat', _wingbeat_cdr(i, stamp))
    assert bag.segment_count == 0, 'rolled with 3 of the 4 wingbeat stamps'
    bag.write('/motor/wingbeat', _wingbeat_cdr(3, beats[3]))        # the last one: roll now
    assert bag.segment_count == 1
    assert [(t.trial_id, t.start_ns, t.end_ns) for t in got] == [('late-beats', start, end)]
    # wingbeats that never come: the roll waits roll_timeout_s, the trial is not whole
    bag.write('/sweep/events', _flapping_event(0, 'no-beats', clock.t, 3))
    bag.write('/motor/wingbeat', _wingbeat_cdr(9, clock.t + DT))      # one only
    k = stream(bag, clock, k, RATE)
    bag.write('/sweep/events', _flapping_event(1, 'no-beats', clock.t, 3))
    k = stream(bag, clock, k, RATE)
    assert bag.segment_count == 1, 'rolled before roll_timeout_s'
    k = stream(bag, clock, k, RATE * 5 // 2)
    assert bag.segment_count == 2
    bag.close()
    assert [t.trial_id for t in got] == ['late-beats']
    assert 'no-beats' not in (tmp_path / 'run' / 'metadata.yaml').read_text()


def test_a_new_start_closes_the_segment_of_windows_still_waiting_for_their_wingbeats(tmp_path):
    """Seen in the fault suite: a recorder stalled 10 s never got one window's wingbeats in, the
    sweep gave up on it and redid the trial, and each new START cancelled the pending roll: the
    recorder never rolled or confirmed again. A START closes the waiting windows' segment as they
    stand (not whole: not confirmed), and the next window is confirmed as usual."""
    clock = FakeClock()
    got = []
    bag = wingbeat_bag(tmp_path / 'run', clock, got, roll_delay_s=0.2, roll_timeout_s=10.0)
    k = stream(bag, clock, 0, RATE // 2)
    bag.write('/sweep/events', _flapping_event(0, 'stalled', clock.t, 3))
    bag.write('/motor/wingbeat', _wingbeat_cdr(0, clock.t + DT))      # one of its four stamps only
    k = stream(bag, clock, k, RATE)
    bag.write('/sweep/events', _flapping_event(1, 'stalled', clock.t, 3))
    k = stream(bag, clock, k, RATE // 2)
    assert bag.segment_count == 0                                   # waiting (roll_timeout_s 10 s)
    start = clock.t
    bag.write('/sweep/events', _flapping_event(0, 'redo', start, 3))  # the sweep's redo
    assert bag.segment_count == 1, 'the START did not close the waiting window\'s segment'
    beats = [start + i * RATE // 4 * DT + DT for i in range(4)]
    for i, stamp in enumerate(beats, 1):
        k = stream(bag, clock, k, RATE // 4)
        bag.write('/motor/wingbeat', _wingbeat_cdr(i, stamp))
    k = stream(bag, clock, k, 20)
    end = clock.t
    bag.write('/sweep/events', _flapping_event(1, 'redo', end, 3))
    k = stream(bag, clock, k, RATE // 2)
    assert bag.segment_count == 2
    bag.close()
    assert [(t.trial_id, t.start_ns, t.end_ns) for t in got] == [('redo', start, end)]
    content = read_bag(tmp_path / 'run')                            # the extra roll lost nothing
    assert len(content['/ft/wrench']) == k and len(content['/sweep/events']) == 4


def test_a_wingbeat_received_before_its_start_event_still_counts(tmp_path):
    """The motor's first wingbeat of a window can reach the recorder before the sweep's START
    (two publishers, no order between them; seen in make demo under load): it still counts, so
    the window is whole and confirmed, not redone 15 s later for want of one wingbeat."""
    clock = FakeClock()
    got = []
    bag = wingbeat_bag(tmp_path / 'run', clock, got, roll_delay_s=0.2, roll_timeout_s=3.0)
    bag.write('/motor/wingbeat', _wingbeat_cdr(0, clock.t))         # the previous trial's: before START
    k = stream(bag, clock, 0, RATE // 2)
    start = clock.t
    beats = [start + i * RATE // 4 * DT + DT for i in range(4)]     # 4 stamps at 4 Hz inside
    k = stream(bag, clock, k, 5)
    bag.write('/motor/wingbeat', _wingbeat_cdr(1, beats[0]))        # the first beat, then START
    bag.write('/sweep/events', _flapping_event(0, 'early-beat', start, 3))
    for i, stamp in enumerate(beats[1:], 2):
        k = stream(bag, clock, k, RATE // 4)
        bag.write('/motor/wingbeat', _wingbeat_cdr(i, stamp))
    k = stream(bag, clock, k, 20)
    end = clock.t
    bag.write('/sweep/events', _flapping_event(1, 'early-beat', end, 3))
    k = stream(bag, clock, k, RATE // 2)                            # samples past END + 0.2 s
    assert bag.segment_count == 1, 'waited for a wingbeat that had already come'
    bag.close()
    assert [(t.trial_id, t.start_ns, t.end_ns) for t in got] == [('early-beat', start, end)]


def test_a_start_event_received_after_samples_stamped_past_it_still_makes_a_whole_trial(tmp_path):
    """Events can lag the samples they are stamped among (seen: START 12 ms late at 1 kHz): the
    samples that arrived first still count for the window, so it is whole, and a real gap is not."""
    clock = FakeClock()
    got = []
    bag = make_bag(tmp_path / 'run', clock, roll_delay_s=0.2, on_trial_closed=got.append)
    bag.open()
    k = stream(bag, clock, 0, RATE // 2)
    start = clock.t + DT // 2
    k = stream(bag, clock, k, 20)                       # 20 samples stamped after START ...
    bag.write('/sweep/events', event_cdr(0, 'late-start', start))   # ... then START arrives
    k = stream(bag, clock, k, RATE)
    bag.write('/sweep/events', event_cdr(1, 'late-start', clock.t))
    k = stream(bag, clock, k, RATE // 2)
    assert [t.trial_id for t in got] == ['late-start'] and got[0].n_samples >= RATE + 20
    # the same late START, but the samples just after it had a 50 ms hole: not whole
    start = clock.t + DT // 2
    clock.t += 50 * DT
    k = stream(bag, clock, k + 50, 20)
    bag.write('/sweep/events', event_cdr(0, 'holed-start', start))
    k = stream(bag, clock, k, RATE)
    bag.write('/sweep/events', event_cdr(1, 'holed-start', clock.t))
    k = stream(bag, clock, k, RATE // 2)
    bag.close()
    assert [t.trial_id for t in got] == ['late-start']


def test_a_stopped_window_is_whole_with_its_own_wingbeats(tmp_path):
    """A window its stopping rule ended (END end_reason 'stopped: ...', end_wingbeats 3 of the
    spec's 40; issue 27) is whole once its 3 + 1 stamps are in, not waiting for 41."""
    clock = FakeClock()
    got = []
    bag = wingbeat_bag(tmp_path / 'run', clock, got, roll_delay_s=0.2, roll_timeout_s=3.0)
    k = stream(bag, clock, 0, RATE // 2)
    start = clock.t
    bag.write('/sweep/events', _flapping_event(0, 'stopped', start, 40))
    for i in range(4):                                              # 4 stamps at 4 Hz inside
        k = stream(bag, clock, k, RATE // 4)
        bag.write('/motor/wingbeat', _wingbeat_cdr(i, clock.t - DT))
    end = clock.t
    bag.write('/sweep/events', _flapping_event(1, 'stopped', end, 40, 'stopped: se_cm 0.001 <= 0.002', 3))
    k = stream(bag, clock, k, RATE // 2)                            # samples past END + 0.2 s
    assert bag.segment_count == 1, 'a stopped window waited for its planned wingbeats'
    bag.close()
    assert [(t.trial_id, t.start_ns, t.end_ns) for t in got] == [('stopped', start, end)]
