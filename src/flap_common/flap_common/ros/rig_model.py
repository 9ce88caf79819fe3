"""Publish the rig model: /robot_description (latched URDF), /tf_static and /tf where tf2_msgs is
importable, and /joint_states (sensor_msgs/JointState) from measured angles.

The mounting is the rig's configuration, read-only parameters of the node that calls this
(motor_node; config/lab_rig.yaml sets them for every node under ``/**``):
``rig.sensor_rpy_rad`` and ``rig.sensor_xyz_m``. On the PyPI install tf2_msgs is not packaged:
then no /tf_static or /tf is published here; the recorder derives /tf_static from
/robot_description into every bag and foxglove_node serves /tf_static and /tf itself.
"""
from __future__ import annotations

from typing import Optional

from sensor_msgs.msg import JointState
from std_msgs.msg import String

from flap_common import rig_model as M
from flap_common import topics
from flap_common.rig import Rig
from flap_common.ros import qos
from flap_common.ros.params import ParameterError, declare
from flap_common.ros.threaded_publisher import ThreadedPublisher
from flap_common.timeutil import ns_to_sec_nanosec

try:     # packaged with a ROS 2 install, not on PyPI
    from tf2_msgs.msg import TFMessage
    from geometry_msgs.msg import TransformStamped
except ImportError:     # pragma: no cover - depends on the install
    TFMessage = None


def declare_mounting(node) -> M.Mounting:
    """The read-only mounting parameters of the rig configuration."""
    rpy = declare(node, 'rig.sensor_rpy_rad', [0.0, 0.0, 0.0],
                  'ft_sensor axes in body: roll, pitch, yaw about fixed x, y, z (REP 103; F_b = R F_s) '
                  '[rad]; the rig configuration (config/lab_rig.yaml), measured with plans/mounting.yaml')
    xyz = declare(node, 'rig.sensor_xyz_m', [0.0, 0.0, 0.0],
                  'ft_sensor centre in body (origin on the pitch axis, body axes) [m]')
    try:
        return M.Mounting(tuple(xyz), tuple(rpy))
    except ValueError as exc:
        raise ParameterError(f'{node.get_name()}: {exc}') from exc


def tf_message(transforms, stamp_ns: int):
    """A tf2_msgs/TFMessage of FrameTransforms (tf2_msgs must be importable)."""
    msg = TFMessage()
    sec, nanosec = ns_to_sec_nanosec(stamp_ns)
    for t in transforms:
        ts = TransformStamped()
        ts.header.stamp.sec, ts.header.stamp.nanosec = sec, nanosec
        ts.header.frame_id, ts.child_frame_id = t.parent, t.child
        tr, q = ts.transform.translation, ts.transform.rotation
        tr.x, tr.y, tr.z = (float(v) for v in t.translation)
        q.x, q.y, q.z, q.w = (float(v) for v in t.rotation)
        msg.transforms.append(ts)
    return msg


class RigModelPublisher:
    """/robot_description and /tf_static once (latched), /joint_states and /tf per reading."""

    def __init__(self, node, rig: Optional[Rig] = None, capacity: int = 200) -> None:
        self._node = node
        self.mounting = declare_mounting(node)
        self.urdf = M.rig_urdf(rig or Rig(), self.mounting)
        self.joints = M.parse_joints(self.urdf)
        self._pub_desc = node.create_publisher(String, topics.relative(topics.ROBOT_DESCRIPTION), qos.LATCHED)
        self._pub_desc.publish(String(data=self.urdf))
        self._pub_joints = ThreadedPublisher(
            node, node.create_publisher(JointState, topics.relative(topics.JOINT_STATES), qos.STATE), capacity)
        self._pub_tf = None
        if TFMessage is not None:
            static = node.create_publisher(TFMessage, topics.relative(topics.TF_STATIC), qos.LATCHED)
            static.publish(tf_message(M.fixed_transforms(self.joints), node.get_clock().now().nanoseconds))
            self._pub_tf = ThreadedPublisher(
                node, node.create_publisher(TFMessage, topics.relative(topics.TF), qos.STATE), capacity)

    def publish_joints(self, t_ns: int, pitch_rad: float, theta_rad: float) -> None:
        """The measured pitch and wing angle at device time ``t_ns``."""
        positions = M.joint_positions(pitch_rad, theta_rad)
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_sec_nanosec(t_ns)
        msg.name = list(positions)
        msg.position = list(positions.values())
        self._pub_joints.publish(msg)
        if self._pub_tf is not None:
            self._pub_tf.publish(tf_message(M.joint_transforms(self.joints, positions), t_ns))

    def close(self, drain_s: float = 1.0) -> None:
        for pub in (self._pub_joints, self._pub_tf):
            if pub is not None:
                pub.close(drain_s=drain_s)
