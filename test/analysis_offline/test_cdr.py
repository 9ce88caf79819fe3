"""Bulk WrenchStamped CDR decode/encode against rosbags' own (de)serializer."""
import numpy as np
import pytest

from flap_common.wrench_cdr import CdrError, decode_wrench_stamped, encode_wrench_stamped

WT = 'geometry_msgs/msg/WrenchStamped'


def make(store, sec, nsec, frame, vals):
    T = store.types
    v3 = T['geometry_msgs/msg/Vector3']
    msg = T[WT](header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec),
                                               frame_id=frame),
                wrench=T['geometry_msgs/msg/Wrench'](force=v3(x=vals[0], y=vals[1], z=vals[2]),
                                                     torque=v3(x=vals[3], y=vals[4], z=vals[5])))
    return msg


@pytest.mark.parametrize('little', [True, False])
def test_decode_matches_rosbags_for_every_frame_id_length(jazzy, little):
    rng = np.random.default_rng(3)
    frames = ['ft_sensor', '', 'a', 'abc', 'abcdefg', 'abcdefgh', 'x' * 13, 'capteur_ü', 'ft_sensor']
    records, expect_t, expect_w = [], [], []
    for k in range(60):
        vals = rng.normal(size=6) * 10.0 ** rng.integers(-3, 4)
        sec, nsec = int(rng.integers(0, 2 ** 31 - 1)), int(rng.integers(0, 10 ** 9))
        raw = bytes(jazzy.serialize_cdr(make(jazzy, sec, nsec, frames[k % len(frames)], vals), WT,
                                        little_endian=little))
        back = jazzy.deserialize_cdr(raw, WT)
        records.append(raw)
        expect_t.append(back.header.stamp.sec * 10 ** 9 + back.header.stamp.nanosec)
        f, t = back.wrench.force, back.wrench.torque
        expect_w.append([f.x, f.y, f.z, t.x, t.y, t.z])
    t, w = decode_wrench_stamped(records)
    assert t.dtype == np.int64 and w.shape == (60, 6)
    np.testing.assert_array_equal(t, np.array(expect_t, np.int64))
    np.testing.assert_array_equal(w, np.array(expect_w))


def test_decode_accepts_memoryviews_and_empty(jazzy):
    raw = bytes(jazzy.serialize_cdr(make(jazzy, 5, 7, 'ft_sensor', [1, 2, 3, 4, 5, 6]), WT))
    t, w = decode_wrench_stamped([memoryview(raw), bytearray(raw)])
    assert list(t) == [5_000_000_007] * 2 and list(w[1]) == [1, 2, 3, 4, 5, 6]
    t, w = decode_wrench_stamped([])
    assert t.shape == (0,) and w.shape == (0, 6)


def test_encode_is_byte_identical_to_rosbags(jazzy):
    rng = np.random.default_rng(4)
    t = rng.integers(0, 2 ** 40, size=20).astype(np.int64)
    w = rng.normal(size=(20, 6))
    ours = encode_wrench_stamped(t, w, 'ft_sensor')
    for k in range(20):
        ref = bytes(jazzy.serialize_cdr(make(jazzy, int(t[k] // 10 ** 9), int(t[k] % 10 ** 9), 'ft_sensor',
                                             w[k].tolist()), WT, little_endian=True))
        assert ours[k] == ref
    t2, w2 = decode_wrench_stamped(ours)
    np.testing.assert_array_equal(t2, t)
    np.testing.assert_array_equal(w2, w)


def test_bad_records_are_named(jazzy):
    raw = bytes(jazzy.serialize_cdr(make(jazzy, 1, 2, 'ft_sensor', [0] * 6), WT))
    with pytest.raises(CdrError, match='record 1'):
        decode_wrench_stamped([raw, raw[:-8]])          # truncated
    with pytest.raises(CdrError, match='record 2'):
        decode_wrench_stamped([raw, raw, raw[:40]])     # far too short
    fake = bytearray(raw)
    fake[12] = 40                                        # frame_id length inconsistent with the size
    with pytest.raises(CdrError, match='record 0'):
        decode_wrench_stamped([bytes(fake)])
