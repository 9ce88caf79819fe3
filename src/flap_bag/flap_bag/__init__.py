"""flap_bag: rosbag2 I/O for flap, with no rclpy.

The contract typestore and message definitions (``msgdefs``, ``typestore``), the contract topic
types (``contract``), the segmented crash-safe writer (``segments``, ``metadata``, ``recovery``,
``salvage``) and the fast ``/ft/wrench`` chunk decoder (``mcapfast``). The recorder and the
offline analyzer both build on it; neither imports the other.
"""
