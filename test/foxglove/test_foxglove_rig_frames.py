"""foxglove_node serves the rig for the 3D panel (issue 25): /robot_description, /joint_states,
/tf_static and /tf (derived from the first two where tf2_msgs is not importable), decoded with
types parsed from the advertised schemas only."""
import math
import re

import numpy as np

from rosproc import NodeProcess, wait_for
from wsclient import FoxgloveTestClient
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from flap_common.rig import Rig

PORT_RE = re.compile(r'serving \d+ channels on ws://[^:]+:(\d+)')
MOUNTING = [0.0, 0.3, -2.5]
RIG_TOPICS = {'/robot_description': 'std_msgs/msg/String', '/joint_states': 'sensor_msgs/msg/JointState',
              '/tf_static': 'tf2_msgs/msg/TFMessage', '/tf': 'tf2_msgs/msg/TFMessage'}


def matrix(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_foxglove_node_serves_the_rig_frames(tmp_path):
    motor = NodeProcess('flap_motor', 'motor_node', {'rig.sensor_rpy_rad': MOUNTING}, log_dir=tmp_path)
    fox = NodeProcess('flap_analysis', 'foxglove_node', {'port': 0}, log_dir=tmp_path)
    with motor, fox:
        wait_for(lambda: PORT_RE.search(fox.log()) or not fox.alive(), 60, 'foxglove_node serving')
        assert fox.alive(), fox.log()
        url = f'ws://127.0.0.1:{PORT_RE.search(fox.log()).group(1)}'
        with FoxgloveTestClient(url) as client:
            client.wait(lambda: set(RIG_TOPICS) <= set(client.channels), 60, 'the rig channels')
            store, types = get_typestore(Stores.EMPTY), {}
            for topic, msgtype in RIG_TOPICS.items():
                ch = client.channels[topic]
                assert ch['schemaName'] == msgtype and ch['encoding'] == 'cdr'
                types.update(get_types_from_msg(ch['schema'], msgtype))
            store.register(types)
            client.subscribe(RIG_TOPICS)
            client.wait(lambda: all(client.messages.get(t) for t in RIG_TOPICS), 60, 'a message on each')
            decode = lambda t, i=-1: store.deserialize_cdr(client.messages[t][i][1], RIG_TOPICS[t])  # noqa: E731
            assert 'name="wing_left"' in decode('/robot_description').data
            static = {t.child_frame_id: t for t in decode('/tf_static').transforms}
            assert static['ft_sensor'].header.frame_id == 'body'
            np.testing.assert_allclose(matrix(static['ft_sensor'].transform.rotation),
                                       Rig(sensor_rpy_rad=tuple(MOUNTING)).sensor_rotation, atol=1e-9)
            joints = decode('/joint_states')
            assert list(joints.name) == ['pitch', 'stroke_left', 'stroke_right']
            moving = {t.child_frame_id: t for t in decode('/tf').transforms}
            assert {'body', 'wing_left', 'wing_right'} <= set(moving)
            assert moving['body'].header.frame_id == 'tunnel'
            # at rest the sim stands at pitch 0 and midstroke: identity rotations
            assert math.isclose(moving['body'].transform.rotation.w, 1.0, abs_tol=1e-6)
