"""flap_sweep.block_watch: a block stream that stopped while the DAQ goes on is noticed, once
confirmed; a backlog that catches up after a stall, or a DAQ that stopped itself, is not."""
import pytest

from flap_sweep.block_watch import NS, BlockWatch


def run(watch, events):
    """events: (recorder time s, 'block'|'status', stamp s, samples_total); checks after each."""
    said = []
    for now, kind, stamp, total in events:
        if kind == 'block':
            watch.block(int(stamp * NS))
        else:
            watch.status(int(stamp * NS), total)
        reason = watch.check(now)
        if reason:
            said.append((now, reason))
    return said


def daq(t0, t1, rate=1000, blocks=True, status_total=None):
    """A DAQ from t0 to t1 (s): blocks every 0.1 s, a status every 0.5 s, delivered at once."""
    out = []
    t = t0
    while t < t1 + 1e-9:
        if blocks:
            out.append((t, 'block', t, 0))
        if abs(t * 2 - round(t * 2)) < 1e-6:
            out.append((t, 'status', t, status_total(t) if status_total else int(t * rate)))
        t = round(t + 0.1, 6)
    return out


def test_blocks_that_stop_while_the_daq_publishes_are_noticed_after_the_confirmation():
    w = BlockWatch(stall_s=3.0, confirm_s=2.0, retry_s=10.0)
    said = run(w, daq(0, 10) + daq(10.1, 30, blocks=False))
    # lag > 3 s from t = 13.5 (status at 13.5 vs block at 10.0); confirmed 2 s later
    # then again after retry_s of quiet and a new confirmation, while it lasts
    assert [round(t, 1) for t, _ in said] == [15.5, 27.5]
    assert 'no /ft/wrench_block for 5.5 s' in said[0][1] and w.resubscribes == 2


def test_a_backlog_delivered_after_a_suspension_is_not_a_stall():
    """Suspended from t = 10 to 20: at 20 the statuses and blocks of the stall arrive within a
    second, statuses first: the lag is seen, but it is gone before the confirmation."""
    w = BlockWatch(stall_s=3.0, confirm_s=2.0)
    backlog = [(20.0, 'status', s / 2, s * 500) for s in range(20, 41)]
    backlog += [(20.0 + (b / 10 - 10) / 10, 'block', b / 10, 0) for b in range(100, 201)]
    assert run(w, daq(0, 10) + backlog + daq(20.1, 30)) == []


def test_a_daq_that_stopped_publishing_is_not_the_recorders_stall():
    w = BlockWatch(stall_s=3.0, confirm_s=2.0)
    frozen = daq(10.1, 30, blocks=False, status_total=lambda t: 10_000)
    assert run(w, daq(0, 10) + frozen) == []


def test_nonsense_settings_are_refused():
    with pytest.raises(ValueError, match='stall_s > 0'):
        BlockWatch(stall_s=0)
