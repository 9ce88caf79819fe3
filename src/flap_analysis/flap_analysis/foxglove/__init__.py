"""Pure core of the Foxglove live view (no rclpy): the channel table, ros2msg schemas, the
WrenchBlock CDR reader and the block-mean decimator behind /ft/wrench_preview."""
