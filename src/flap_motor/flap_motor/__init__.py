"""Actuators: wingbeat motor, pitch arm and tunnel fan, with sim, Galil and manual backends.. Everything outside ``flap_motor.ros`` is pure Python (no rclpy)."""
