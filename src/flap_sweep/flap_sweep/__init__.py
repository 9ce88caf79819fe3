"""Sweep orchestrator, lossless recorder and the demo supervisor.. Everything outside ``flap_sweep.ros`` is pure Python (no rclpy)."""
