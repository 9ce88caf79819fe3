"""flap_common.ring: the hand-off that lets a loop publish without ever waiting for a reader.

The sink here blocks on an Event, as a DDS publish does for a dead shared-memory reader:
``put`` must still return at once, the oldest items go first and every one is counted.
"""
import threading

import pytest

from flap_common.ring import BlockRing, RingDrainer


def test_put_drops_the_oldest_beyond_capacity_and_counts_them():
    ring = BlockRing(10)
    for i in range(5):
        assert ring.put(('block', i), 3) == (3 if i >= 3 else 0)   # 5 x 3 samples into 10
    assert ring.held_samples == 9 and ring.held_items == 3
    assert ring.dropped_samples == 6 and ring.dropped_items == 2
    assert ring.high_water == 9           # measured after the drop: never above capacity
    assert [ring.get(0.0) for _ in range(4)] == [('block', 2), ('block', 3), ('block', 4), None]


def test_an_item_larger_than_the_ring_is_kept_alone():
    ring = BlockRing(5)
    ring.put('a', 2)
    assert ring.put('big', 8) == 2         # the old one goes, the newest always stays
    assert ring.held_samples == 8 and ring.get(0.0) == 'big'


def test_capacity_must_be_positive():
    with pytest.raises(ValueError, match='at least one sample'):
        BlockRing(0)


def test_close_wakes_a_waiting_get():
    ring = BlockRing(4)
    got = []
    t = threading.Thread(target=lambda: got.append(ring.get(60.0)))
    t.start()
    ring.close()
    t.join(timeout=10)
    assert not t.is_alive() and got == [None]


def test_a_blocked_sink_never_blocks_put_and_the_stream_resumes_with_the_newest():
    release = threading.Event()
    entered = threading.Event()
    seen = []

    def sink(item):
        seen.append(item)
        entered.set()
        release.wait(60.0)                # a publish stuck on a dead reader

    ring = BlockRing(4)
    drainer = RingDrainer(ring, sink, 'test-drainer').start()
    try:
        ring.put(0)
        assert entered.wait(10.0)         # the thread is now stuck in the sink with item 0
        for i in range(1, 101):           # all return although nothing is taken
            ring.put(i)
        assert ring.held_items == 4 and ring.dropped_samples == 96
        release.set()
        assert drainer.drain(10.0) == 0
        assert seen == [0, 97, 98, 99, 100] and drainer.delivered == 5
        # every item put is delivered, dropped and counted, or still held
        assert drainer.delivered + ring.dropped_samples + ring.held_samples == 101
    finally:
        release.set()
        assert drainer.stop(10.0)


def test_drain_waits_for_the_item_in_the_sink_and_errors_are_counted_not_fatal():
    errors = []
    gate = threading.Event()

    def sink(item):
        gate.wait(60.0)
        if item == 'bad':
            raise RuntimeError('publish failed')

    ring = BlockRing(10)
    drainer = RingDrainer(ring, sink, 'test-drainer', errors.append).start()
    try:
        for item in ('a', 'bad', 'b'):
            ring.put(item)
        assert drainer.drain(0.3) == 2    # 'a' is in the sink, the other two wait
        gate.set()
        assert drainer.drain(10.0) == 0
        assert drainer.delivered == 2 and drainer.errors == 1
        assert [str(e) for e in errors] == ['publish failed'] and drainer.alive
    finally:
        gate.set()
        assert drainer.stop(10.0)
    assert not drainer.alive


def test_stop_with_a_sink_stuck_forever_returns_false_after_join_s():
    block = threading.Event()
    ring = BlockRing(2)
    drainer = RingDrainer(ring, lambda item: block.wait(60.0), 'test-drainer').start()
    ring.put('x')
    try:
        assert drainer.drain(0.2) == 0 and ring.taken_items == 1   # taken, not delivered
        assert drainer.stop(0.2) is False                          # never hangs the caller
    finally:
        block.set()
