"""The recorder's /ft/wrench from blocks: each sample its own WrenchStamped and stamp; losses exact."""
import numpy as np

from flap_common.wrench_cdr import decode_wrench_stamped
from flap_sweep.block_samples import BlockSamples

FS = 9000.0


def block(first, n, t0=1_700_000_000_000_000_000):
    w = np.column_stack([np.arange(first, first + n, dtype=float)] + [np.full(n, k) for k in range(1, 6)])
    return t0 + round(first * 1e9 / FS), FS, first, 'ft_sensor', w


def test_every_sample_becomes_a_wrench_stamped_with_its_own_stamp():
    e = BlockSamples()
    records, stamps, gap = e.expand(*block(0, 900))
    assert gap is None and len(records) == 900
    t, w = decode_wrench_stamped(records)
    assert np.array_equal(t, stamps)
    assert set(np.diff(t)) <= {111111, 111112}              # 9 kHz, its own stamp each
    assert np.array_equal(w[:, 0], np.arange(900.0)) and np.all(w[:, 5] == 5.0)
    assert records[0][4:8] != records[1][4:8] or records[0][8:12] != records[1][8:12]


def test_a_missing_block_is_counted_exactly_and_a_restart_is_not_a_loss():
    e = BlockSamples()
    e.expand(*block(0, 900))
    e.expand(*block(900, 900))
    _, _, gap = e.expand(*block(2700, 900))                  # the block at 1800 never arrived
    assert gap is not None and (gap.first_index, gap.n) == (1800, 900)
    assert gap.before_ns - gap.after_ns == round(2700 * 1e9 / FS) - round(1799 * 1e9 / FS)
    assert (e.lost, e.n_gaps, e.samples) == (900, 1, 2700)
    _, _, gap = e.expand(*block(0, 900))                     # a restarted DAQ counts from 0 again
    assert gap is None and e.restarts == 1 and e.lost == 900
