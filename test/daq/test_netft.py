"""Net F/T backend against the emulator on loopback: RDT loss, duplicates, reordering,
status words, and the configuration read from the box (READCALINFO, netftapi2.xml)."""
import re
import time

import numpy as np
import pytest

from flap_daq import rdt
from flap_daq.backend import BackendFault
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
    readings = []                          # every host-clock reading the backend takes

    def clock_ns():
        readings.append(time.time_ns())
        return readings[-1]
    with RdtEmulator(n_records=200) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, sample_rate_hz=1000, block_rate_hz=10,
                          stale_s=0.3, calinfo_port=emu.calinfo_port, clock_ns=clock_ns)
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
    # the new stream's first sample is placed by the clock model on the host clock: after the
    # first stream ended and no later than a host-clock reading the backend took (causality, not
    # a wall-clock bound: delivery under load may lag by any amount)
    first_end_ns = first[-1].t0_ns + len(first[-1]) * 1_000_000
    assert first_end_ns < again[0].t0_ns <= max(readings)


def test_rate_above_rdt_limit_refused():
    with pytest.raises(ValueError, match='7000'):
        NetFTBackend('127.0.0.1', 1, sample_rate_hz=9000)


def test_counts_units_and_rate_read_from_the_box():
    with RdtEmulator(n_records=300, rate_hz=1000, counts_per_force=100_000,
                     counts_per_torque=2_000_000) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, block_rate_hz=10,
                          calinfo_port=emu.calinfo_port, http_port=emu.http_port)
        be.start()
        try:
            blocks = read_all(be, 300)
        finally:
            be.stop()
    assert emu.calinfo_requests == 1
    assert be.sample_rate_hz == 1000.0 and be.block_n == 100
    assert be.cpf == 1e5 and be.cpt == 2e6 and be.calinfo.units == 'N / N-m'
    np.testing.assert_allclose(blocks[0].data[0],
                               np.array(counts_for(1)) / [1e5, 1e5, 1e5, 2e6, 2e6, 2e6])


def test_given_parameters_skip_the_box_queries():
    with RdtEmulator(n_records=100, rate_hz=1000) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, sample_rate_hz=1000, counts_per_force=1e6,
                          counts_per_torque=1e6, calinfo_port=1, http_port=1)
        be.start()                                      # nothing listens on port 1: not asked
        try:
            assert sum(len(b) for b in read_all(be, 100)) == 100
        finally:
            be.stop()
    assert emu.calinfo_requests == 0


@pytest.mark.parametrize('force_units, torque_units, words', [(1, 1, 'lbf / lbf-in'),
                                                              (2, 4, 'N / N-mm')])
def test_non_si_units_are_refused(force_units, torque_units, words):
    with RdtEmulator(n_records=10, force_units=force_units, torque_units=torque_units) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, calinfo_port=emu.calinfo_port,
                          http_port=emu.http_port)
        with pytest.raises(BackendFault, match='N and N-m') as err:
            be.start()
    assert words in str(err.value) and emu.streams_started == 0


def test_unreachable_box_is_a_clear_fault():
    with pytest.raises(BackendFault, match='READCALINFO'):
        NetFTBackend('127.0.0.1', 1, calinfo_port=1).start()


def test_duplicates_and_reordered_records_are_dropped_and_counted():
    # 100 and 200 sent twice; 300 sent after 301 (then its difference is 2^32 - 1: older)
    with RdtEmulator(n_records=1000, rate_hz=7000, duplicate={100, 200}, reorder={300}) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, sample_rate_hz=7000, counts_per_force=1e6,
                          counts_per_torque=1e6, block_rate_hz=10)
        be.start()
        try:
            blocks = read_all(be, 999)
        finally:
            be.stop()
    idx = np.concatenate([b.first_index + np.arange(len(b)) for b in blocks])
    assert len(idx) == 999 and np.all(np.diff(idx) >= 1)         # no repeated index
    assert 299 not in idx                                        # 300's slot: lost
    assert be.health.samples_duplicate == 3 and be.health.samples_dropped == 1
    data = np.concatenate([b.data for b in blocks])
    expect = np.array([counts_for(int(i) + 1) for i in idx], dtype=float) / 1e6
    np.testing.assert_allclose(data, expect)                     # each index its own record


def test_status_word_is_a_sensor_fault():
    with RdtEmulator(n_records=700, rate_hz=7000, status={350: 0x80010000}) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, sample_rate_hz=7000, counts_per_force=1e6,
                          counts_per_torque=1e6, block_rate_hz=10, status_hold_s=30.0)
        be.start()
        try:
            blocks = read_all(be, 700)
        finally:
            be.stop()
    assert sum(len(b) for b in blocks) == 700                    # the samples still arrive
    assert be.health.status_errors == 1 and be.health.last_status == 0x80010000
    assert not be.health.ok and '0x80010000' in be.health.message
    assert any(b.status == 0x80010000 for b in blocks)


def test_sequence_step_rules():
    assert rdt.sequence_step(5, 6) == 1 and rdt.sequence_step(5, 8) == 3
    assert rdt.sequence_step(5, 5) == 0 and rdt.sequence_step(6, 5) == 0
    assert rdt.sequence_step(0xFFFFFFFF, 0) == 1                # wrap-around is not a restart
    assert rdt.sequence_step(1, 1 + 2**31) == 0 and rdt.sequence_step(1, 2**31) == 2**31 - 1


def test_no_default_host():
    with pytest.raises(ValueError, match='netft.host'):
        NetFTBackend('', 49152)


def test_a_rate_that_differs_from_the_box_is_refused_naming_the_box_value():
    with RdtEmulator(n_records=10, rate_hz=1000) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, sample_rate_hz=500, counts_per_force=1e6,
                          counts_per_torque=1e6, http_port=emu.http_port)
        with pytest.raises(BackendFault, match='streams RDT at 1000 Hz') as err:
            be.start()
    assert 'set the rate to 1000' in str(err.value) and emu.streams_started == 0


def test_the_box_clock_is_mapped_and_its_real_rate_checked_against_comrdtrate():
    """rdt_sequence is the box's clock: a box whose records come 3000 ppm fast is mapped onto the
    host timeline (the drift estimated), one 2 % off its comrdtrate is a fault naming both rates."""
    with RdtEmulator(n_records=1200, rate_hz=200, clock_drift_ppm=3000.0,
                     delivery_jitter_s=0.002) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, counts_per_force=1e6, counts_per_torque=1e6,
                          block_rate_hz=20, http_port=emu.http_port)
        be.clock_options = {'bin_s': 0.25, 'knot_s': 0.25, 'window_s': 30.0}
        be.start()
        try:
            blocks = read_all(be, 1200)
        finally:
            be.stop()
    st = be.clock.status()
    assert st.drift_ppm == pytest.approx(3000.0, abs=1500.0)    # 6 s under a loaded scheduler
    assert be.health.ok and be.ft_per_record == 4.0
    # the last record's stamp is where the box sent it (not t0 + i / comrdtrate: 11 ms off by then)
    b = blocks[-1]
    seq = b.first_index + len(b)                 # rdt_sequence of its last record
    sent = emu.stream_t0[0] * 1e9 + (seq - 1) / (200 * 1.003) * 1e9
    assert abs(b.stamps_ns()[-1] - sent) < 5e6, (b.stamps_ns()[-1] - sent) / 1e6
    with RdtEmulator(n_records=1000, rate_hz=200, clock_drift_ppm=20000.0) as emu:
        be = NetFTBackend('127.0.0.1', emu.port, counts_per_force=1e6, counts_per_torque=1e6,
                          block_rate_hz=20, http_port=emu.http_port)
        be.clock_options = {'bin_s': 0.25, 'knot_s': 0.25, 'window_s': 30.0}
        be.start()
        try:
            read_all(be, 1000)
        finally:
            be.stop()
    assert not be.health.ok
    assert 'not the 200 Hz of comrdtrate' in be.health.message
    assert re.search(r'arrive at 20[345]\.\d Hz', be.health.message), be.health.message
