"""The rig in TF from the sim graph (issue 25): motor_node's /robot_description and /joint_states,
and the recorder's bag holding /tf_static (body -> ft_sensor = the configured mounting), the
joint states following the pitch steps, and an extra topic of a type outside the contract."""
import math
import time

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from flap_bag.msgdefs import connection_types
from flap_common.rig import Rig
from rosproc import NodeProcess, Probe, wait_for

MOUNTING = [0.1, -0.2, 3.578]
OFFSET = [0.01, 0.0, -0.02]


def matrix(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def read_with_stored_definitions(bag):
    """topic -> messages, decoded only with the definitions the bag itself stores."""
    out, store = {}, get_typestore(Stores.EMPTY)
    with Reader(bag) as reader:
        types = {}
        for conn in reader.connections:
            types.update(connection_types(conn))
        store.register(types)
        for conn, _t, data in reader.messages():
            out.setdefault(conn.topic, []).append(store.deserialize_cdr(data, conn.msgtype))
    return out


@pytest.fixture
def probe():
    with Probe('rig_frames_probe') as p:
        yield p


def test_sim_graph_bag_holds_the_rig_frames_joint_states_and_an_extra_topic(tmp_path, probe):
    from flap_msgs.msg import WingState
    from flap_msgs.srv import SetPitch
    from sensor_msgs.msg import JointState, Temperature
    from std_msgs.msg import String
    from diagnostic_msgs.msg import DiagnosticArray
    from flap_common.ros import qos

    bag = tmp_path / 'bag'
    temp_pub = probe.node.create_publisher(Temperature, '/lab/air_temperature', qos.STATE)
    rec = NodeProcess('flap_sweep', 'recorder_node', {
        'bag_path': str(bag), 'fsync': False,
        'extra_topics': ['/lab/air_temperature:sensor_msgs/msg/Temperature']}, log_dir=tmp_path).start()
    motor = NodeProcess('flap_motor', 'motor_node', {
        'rig.sensor_rpy_rad': MOUNTING, 'rig.sensor_xyz_m': OFFSET, 'pitch_rate_degps': 30.0,
        'pitch_settle_s': 0.0}, log_dir=tmp_path)
    try:
        wait_for(lambda: 'recording ' in rec.log() or not rec.alive(), 60, 'the recorder ready line')
        assert rec.alive(), rec.log()
        wait_for(lambda: temp_pub.get_subscription_count() >= 1, 60, 'the recorder on the extra topic')
        motor.start()
        states = probe.collect(WingState, '/motor/state', qos.STATE)
        joints = probe.collect(JointState, '/joint_states', qos.STATE)
        descriptions = probe.collect(String, '/robot_description', qos.LATCHED)
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        wait_for(lambda: states and descriptions, 60, 'motor_node state and robot description')
        assert 'name="ft_sensor"' in descriptions[-1].data
        # the recorder has matched motor_node's /joint_states before the pitch moves
        wait_for(lambda: any(kv.key == 'count /joint_states' and int(kv.value) > 0
                             for d in diags for st in d.status if st.name == 'recorder_node: bag'
                             for kv in st.values), 60, 'the recorder recording /joint_states')
        for pitch in (math.radians(6), math.radians(-4)):
            assert probe.call(SetPitch, '/motor/set_pitch', SetPitch.Request(pitch_rad=pitch)).success
            wait_for(lambda: abs(states[-1].pitch_rad - pitch) < 1e-4, 60, f'pitch {pitch}')
            for k in range(3):
                temp_pub.publish(Temperature(temperature=20.0 + k))
            time.sleep(0.3)    # a few more joint states at the settled pitch
        # live: measured pitch on /joint_states, the same as /motor/state's
        assert list(joints[-1].name) == ['pitch', 'stroke_left', 'stroke_right']
        assert joints[-1].position[0] == pytest.approx(states[-1].pitch_rad, abs=1e-3)
    finally:
        motor.stop(timeout=30)
        time.sleep(0.5)
        assert rec.stop(timeout=30) == 0, rec.log()
    got = read_with_stored_definitions(bag)
    tf = [t for m in got['/tf_static'] for t in m.transforms if t.child_frame_id == 'ft_sensor']
    assert tf and tf[-1].header.frame_id == 'body'
    np.testing.assert_allclose(matrix(tf[-1].transform.rotation),
                               Rig(sensor_rpy_rad=tuple(MOUNTING)).sensor_rotation, atol=1e-9)
    tr = tf[-1].transform.translation
    assert [tr.x, tr.y, tr.z] == pytest.approx(OFFSET)
    assert 'ft_sensor' in got['/robot_description'][-1].data
    pitches = [m.position[0] for m in got['/joint_states']]
    reached = [i for i, p in enumerate(pitches) if abs(p - math.radians(6)) < 1e-4]
    back = [i for i, p in enumerate(pitches) if abs(p - math.radians(-4)) < 1e-4]
    assert reached and back and reached[0] < back[0], 'joint states follow the pitch steps in order'
    # the pitch moves at the slew rate: never a jump to the setpoint
    assert max(abs(a - b) for a, b in zip(pitches, pitches[1:])) < math.radians(2)
    # /tf: the body about -y by the measured pitch (nose up positive), so a bag replays it moving
    body = [t.transform.rotation for m in got['/tf'] for t in m.transforms if t.child_frame_id == 'body']
    angles = [2 * math.atan2(-q.y, q.w) for q in body]
    assert any(abs(a - math.radians(6)) < 1e-4 for a in angles) and any(abs(a + math.radians(4)) < 1e-4 for a in angles)
    temps = [m.temperature for m in got['/lab/air_temperature']]
    assert temps[:3] == [20.0, 21.0, 22.0] and len(temps) == 6


@pytest.mark.parametrize('entry,words', [
    ('/nobody/publishes', "give it as '/nobody/publishes:pkg/msg/Name'"),
    ('/x:not_a_pkg/msg/Nothing', 'not_a_pkg/msg/Nothing.msg is not in'),
    ('/ft/wrench:geometry_msgs/msg/WrenchStamped', 'is a contract topic'),
])
def test_bad_extra_topics_are_refused_with_the_fix(tmp_path, entry, words):
    rec = NodeProcess('flap_sweep', 'recorder_node', {'bag_path': str(tmp_path / 'bag'),
                                                      'extra_topics': [entry]}, log_dir=tmp_path).start()
    try:
        assert rec.wait(timeout=60) == 2, rec.log()
    finally:
        rec.stop()
    assert words in rec.log(), rec.log()
