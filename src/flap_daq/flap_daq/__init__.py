"""F/T acquisition: the daq_node and its sim, NI-DAQmx and ATI Net F/T backends.. Everything outside ``flap_daq.ros`` is pure Python (no rclpy)."""
