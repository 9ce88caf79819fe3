"""Net F/T backend against the RDT emulator on loopback, including a dropped packet."""
import time

import numpy as np
import pytest

from flap_daq.backends.netft import NetFTBackend
from rdt_emulator import RdtEmulator, counts_for


def read_all(backend, expect, timeout=15.0):
    blocks = []
    deadline = time.monotonic() + timeout
    while sum(len(b) for b in blocks) < expect and time.monotonic() < deadline:
        b = backend.read_block(0.2)
        if b is not None:
            blocks.append(b)
    return blocks


def test_stream_scaling_and_a_dropped_packet():
    with RdtEmulator(n_records=3000, drop={1234}) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, sample_rate_hz=7000, counts_per_force=1e6,
                          counts_per_torque=1e6, block_rate_hz=10)
        be.start()
        try:
            blocks = read_all(be, 2999)
        finally:
            be.stop()
    assert emu.requests[0] == (0x1234, 2, 0)          # start real-time streaming, infinite
    assert emu.requests[-1][1] == 0                   # stop on the way out
    n = sum(len(b) for b in blocks)
    assert n == 2999
    assert be.health.samples_dropped == 1
    # blocks are contiguous on both sides of the gap; the gap is exactly one index
    for a, b in zip(blocks, blocks[1:]):
        jump = b.first_index - (a.first_index + len(a))
        assert jump == (1 if a.first_index + len(a) == 1233 else 0)
    idx = np.concatenate([b.first_index + np.arange(len(b)) for b in blocks])
    data = np.concatenate([b.data for b in blocks])
    assert 1233 not in idx and idx[-1] == 2999
    seq = idx + 1                                      # rdt_sequence starts at 1
    expect = np.array([counts_for(int(s)) for s in seq], dtype=float) / 1e6
    np.testing.assert_allclose(data, expect)
    # stamps follow the index on the host clock at 7 kHz
    b = blocks[-1]
    assert (b.stamps_ns()[-1] - blocks[0].t0_ns) == pytest.approx((idx[-1] - idx[0]) / 7000 * 1e9, abs=1)


def test_counts_per_unit_parameters():
    with RdtEmulator(n_records=100) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, sample_rate_hz=1000, counts_per_force=1e5,
                          counts_per_torque=2e6, block_rate_hz=10)
        be.start()
        try:
            blocks = read_all(be, 100)
        finally:
            be.stop()
    first = blocks[0].data[0]
    np.testing.assert_allclose(first, np.array(counts_for(1)) / [1e5, 1e5, 1e5, 2e6, 2e6, 2e6])


def test_reconnects_when_the_stream_stops():
    with RdtEmulator(n_records=200) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, sample_rate_hz=1000, block_rate_hz=10,
                          stale_s=0.3)
        be.start()
        try:
            first = read_all(be, 200)
            assert sum(len(b) for b in first) == 200
            deadline = time.monotonic() + 10
            again = []
            while emu.streams_started < 2 and time.monotonic() < deadline:
                b = be.read_block(0.2)
                if b is not None:
                    again.append(b)
            again += read_all(be, 50)
        finally:
            be.stop()
    assert emu.streams_started >= 2 and be.health.reconnects >= 1
    assert sum(len(b) for b in again) >= 50
    # the new stream is placed on the host clock: the dead time counts as lost samples
    jump = again[0].first_index - (first[-1].first_index + len(first[-1]))
    assert jump > 0.3 * 1000 * 0.5 and be.health.samples_dropped == jump
    assert abs(again[0].t0_ns - time.time_ns()) < 2e9


def test_rate_above_rdt_limit_refused():
    with pytest.raises(ValueError, match='7000'):
        NetFTBackend('127.0.0.1', 1, sample_rate_hz=9000)
