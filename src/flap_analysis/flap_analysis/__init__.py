"""QSBE model, cycle-averaged reduction and stability slopes; live analysis node and offline bag analyzer.. Everything outside ``flap_analysis.ros`` is pure Python (no rclpy)."""
