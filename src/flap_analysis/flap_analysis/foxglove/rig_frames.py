"""/tf_static and /tf for the Foxglove view where tf2_msgs is not importable (the PyPI install):
derived from /robot_description (the URDF's fixed joints) and /joint_states (its moving joints),
serialized with the contract typestore, so the 3D panel draws the rig pitching and flapping."""
from __future__ import annotations

from typing import Optional

from flap_bag.tf_cdr import joint_state_positions, string_data, tf_message_cdr
from flap_common import rig_model


class RigFrames:
    """Keeps the latest robot description's joints; turns joint states into /tf records."""

    def __init__(self, store) -> None:
        self.store = store
        self.joints: list = []

    def on_description(self, cdr: bytes, stamp_ns: int) -> bytes:
        """The /tf_static record of a /robot_description (ValueError if it is no URDF)."""
        self.joints = rig_model.parse_joints(string_data(self.store, cdr))
        return tf_message_cdr(self.store, rig_model.fixed_transforms(self.joints), stamp_ns)

    def on_joint_states(self, cdr: bytes) -> Optional[bytes]:
        """The /tf record of a /joint_states (None until a description has arrived)."""
        if not self.joints:
            return None
        stamp, positions = joint_state_positions(self.store, cdr)
        transforms = rig_model.joint_transforms(self.joints, positions)
        return tf_message_cdr(self.store, transforms, stamp) if transforms else None
