"""Pure helpers: CDR encoder vs rclpy's serializer, tare rules, saturation."""
import numpy as np
import pytest

from flap_common.wrench_cdr import WrenchStampedEncoder, decode_one
from flap_daq.saturation import SaturationMonitor
from flap_daq.tare import MotorSnapshot, TareCollector, tare_refusal, unsteady_refusal


@pytest.mark.parametrize('frame', ['ft_sensor', 'x', 'a_longer_frame_name'])
def test_encoder_matches_rclpy_serialisation(frame):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message
    enc = WrenchStampedEncoder(frame)
    stamps = np.array([1_797_000_000_123_456_789, 5])
    w = np.array([[1.5, -2, 3, 4e-3, -5e-3, 6e-3], [0, 0, 0, 0, 0, 1]])
    out = enc.encode(stamps, w)
    for raw, t, row in zip(out, stamps, w):
        m = WrenchStamped()
        m.header.frame_id = frame
        m.header.stamp.sec, m.header.stamp.nanosec = int(t // 10**9), int(t % 10**9)
        (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
         m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z) = [float(v) for v in row]
        ref = serialize_message(m)
        pad_start = 16 + len(frame) + 1        # rclpy leaves alignment padding uninitialised
        assert len(raw) == len(ref)
        assert raw[:pad_start] == ref[:pad_start]
        assert raw[enc.data_offset:] == ref[enc.data_offset:]
        back = deserialize_message(raw, WrenchStamped)
        assert back.header.frame_id == frame and back.wrench.torque.z == row[5]
        t2, vals = decode_one(raw)
        assert t2 == t and np.array_equal(vals, row)


def test_tare_refusals():
    assert tare_refusal(None, False) is None
    assert tare_refusal(MotorSnapshot(0, 0.0), False) is None
    assert 'flapping' in tare_refusal(MotorSnapshot(2, 3.0, 'RUNNING'), False)
    assert 'flapping' in tare_refusal(MotorSnapshot(0, 0.5), False)      # coasting down
    assert 'saturated' in tare_refusal(None, True)


def test_tare_collector_averages_exactly_n():
    c = TareCollector(5)
    c.feed(np.arange(18.0).reshape(3, 6))
    assert not c.wait(0)
    c.feed(np.full((4, 6), 100.0))
    assert c.wait(0) and c.count == 5
    expect = (np.arange(18.0).reshape(3, 6).sum(0) + 200) / 5
    np.testing.assert_allclose(c.offsets(), expect)


def test_unsteady_load_is_refused():
    rated = np.array([65, 65, 200, 5, 5, 5.0])
    assert unsteady_refusal(np.full(6, 1e-3), rated) is None
    msg = unsteady_refusal(np.array([0, 0, 2.0, 0, 0, 0]), rated)
    assert 'Fz' in msg and 'not steady' in msg


def test_saturation_fraction_and_period():
    s = SaturationMonitor(np.array([10, 10, 10, 1, 1, 1.0]), 0.8)
    assert not s.update(np.array([[7.9, 0, 0, 0, 0, 0.1]]))
    assert s.update(np.array([[0, 0, -8.5, 0, 0, 0]]))
    assert s.saturated_axes == [2]
    np.testing.assert_allclose(s.take_period(), [0.79, 0, 0.85, 0, 0, 0.1])
    assert not s.update(np.zeros((1, 6)))
    np.testing.assert_allclose(s.take_period(), 0)


def test_tare_collector_skips_samples_stamped_before_the_settle_stamp():
    import numpy as np
    from flap_daq.tare import TareCollector
    stamps = np.arange(100, dtype=np.int64) * 1000
    raw = np.zeros((100, 6))
    raw[:50] = 7.0                        # before settling: the old pitch's offset
    raw[50:] = 1.0
    c = TareCollector(30, not_before_ns=50_000)
    c.feed(raw[:40], stamps[:40])         # all before the stamp: nothing counts
    assert c.count == 0 and not c.wait(0) and c.skipped == 40
    c.feed(raw[40:], stamps[40:])
    assert c.wait(0) and c.count == 30 and c.first_ns == 50_000
    np.testing.assert_allclose(c.offsets(), 1.0)


def test_sensor_axes_rotation_is_r_transpose():
    import math
    import numpy as np
    from flap_daq.backends.sim import rpy_matrix, to_sensor_axes
    # yaw 90 deg: the sensor x axis points along body y; a body +y force reads +x in the sensor
    r = rpy_matrix(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    w = to_sensor_axes(np.array([[0.0, 2.0, 0.0, 0.0, 0.0, 3.0]]), r)
    np.testing.assert_allclose(w, [[2.0, 0.0, 0.0, 0.0, 0.0, 3.0]], atol=1e-12)
    # roll then pitch then yaw about fixed axes: R = Rz Ry Rx, checked on one vector by hand
    r = rpy_matrix(math.pi / 2, math.pi / 2, 0.0)
    np.testing.assert_allclose(r @ [0, 1, 0], [1, 0, 0], atol=1e-12)   # Rx: y->z, Ry: z->x


def test_a_tare_is_refused_while_the_latest_tunnel_state_says_the_wind_is_on():
    from flap_daq.tare import TunnelSnapshot, wind_refusal
    assert wind_refusal(None) is None                                  # no tunnel heard
    assert wind_refusal(TunnelSnapshot(0.0, 0.05, 'sim', 0.1)) is None     # wind off
    assert wind_refusal(TunnelSnapshot(0.0, 0.6, 'pitot', 0.1)) is None    # our own unzeroed pitot
    # a tunnel_node that died with the fan on: its last state, however old, still says so
    why = wind_refusal(TunnelSnapshot(4.0, 3.99, 'sim', 7.5))
    assert why.startswith('refused: the latest /tunnel/state (7.5 s old)') and 'setpoint 4 m/s' in why
    assert wind_refusal(TunnelSnapshot(0.0, 1.2, 'sim', 0.1)) is not None   # spinning down
