"""flap_sweep.disk_space: free space against the recorder's write rate (pure; statvfs and clock injected)."""
import os

from flap_sweep.disk_space import ERROR, OK, WARN, DiskReport, DiskWatch, refusal


class FakeFs:
    def __init__(self, free: int, total: int = 100_000_000_000) -> None:
        self.free, self.total = free, total

    def __call__(self, _path):
        return os.statvfs_result((4096, 4096, self.total // 4096, self.free // 4096, self.free // 4096,
                                  0, 0, 0, 0, 255))


def test_hours_left_warns_below_min_free_hours_at_the_measured_rate(tmp_path):
    fs, now = FakeFs(free=8_000_000_000), [0.0]
    watch = DiskWatch(tmp_path, min_free_hours=1.0, assumed_rate_bps=4e9 / 3600, statvfs=fs,
                      clock=lambda: now[0])
    r = watch.report(0)
    assert r.level == OK and not r.rate_measured and abs(r.hours_left - 2.0) < 1e-6
    for t in range(1, 12):                   # 1.2 MB/s measured: 4.3 GB/h
        now[0] = float(t)
        r = watch.report(t * 1_200_000)
    assert r.rate_measured and abs(r.rate_bps - 1_200_000) < 1
    fs.free = 3_000_000_000                  # 3 GB: 42 min at 4.3 GB/h
    now[0] = 12.0
    r = watch.report(12 * 1_200_000)
    assert r.level == WARN and '42 min of recording left' in r.message and 'min_free_hours 1 h' in r.message


def test_a_plan_bigger_than_the_free_space_is_refused_with_both_numbers(tmp_path):
    watch = DiskWatch(tmp_path, statvfs=FakeFs(free=2_000_000_000), assumed_rate_bps=4e9 / 3600)
    r = watch.report(None)
    why = refusal(r, plan_s=3 * 3600)
    assert 'needs about 12.0 GB' in why and 'only 2.0 GB are free' in why and watch.mount in why
    assert refusal(r, plan_s=600) is None
    assert refusal(None, plan_s=1e9) is None       # no recorder: nothing to check


def test_a_failed_write_is_an_error_that_round_trips_through_the_message_values(tmp_path):
    watch = DiskWatch(tmp_path, statvfs=FakeFs(free=0))
    watch.full_error = 'no space left writing /bag/x.mcap: No space left on device'
    r = watch.report(10)
    assert r.level == ERROR and r.disk_full and r.message.startswith('DISK FULL')
    back = DiskReport.from_values(r.level, r.message, r.to_values())
    assert back.disk_full and back.free_bytes == 0 and back.mount == watch.mount
    assert 'recorder cannot write' in refusal(back, plan_s=1)


def test_how_far_the_recorder_has_written_survives_the_status_to_the_nanosecond(tmp_path):
    """written_through_ns (the sweep waits on it) is a host stamp of 19 digits: not via float."""
    watch = DiskWatch(tmp_path, statvfs=FakeFs(free=2_000_000_000))
    r = watch.report(10)
    assert DiskReport.from_values(r.level, r.message, r.to_values()).written_through_ns == 0
    r.written_through_ns = 1_766_000_123_456_789_123
    back = DiskReport.from_values(r.level, r.message, r.to_values())
    assert back.written_through_ns == 1_766_000_123_456_789_123
    assert DiskReport.from_values(0, '', {'written_through_ns': 'x'}).written_through_ns == 0
