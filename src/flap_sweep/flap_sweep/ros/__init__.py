"""rclpy node classes (thin wrappers around the pure-Python core)."""
