"""rclpy helpers shared by the flap nodes (the only part of flap_common that imports rclpy)."""
