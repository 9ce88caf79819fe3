# The lab's rig (BreuerLab "Flapperoo", LAB-RIG.md): tunnel_node's part.
#   ros2 run flap_motor tunnel_node --ros-args --params-file config/lab_rig.yaml
# Values from the lab's MATLAB (Flapperoo/VFD/*.m); items marked CONFIRM are not known from it.
tunnel_node:
  ros__parameters:
    backend: abb
    wind_source: pitot              # CONFIRM: a transducer node publishes /tunnel/dynamic_pressure [Pa];
                                    # without one use operator (read the tunnel's speed display)
    max_wind_speed_mps: 6.0
    at_setpoint_band_mps: 0.1       # CONFIRM against the pitot's noise at steady speed
    wind_timeout_s: 2.0
    watchdog_timeout_s: 2.0         # the fan's lease (the sweep's /motor/heartbeat)
    temperature_k: 293.15           # used only while /tunnel/temperature is not published
    pressure_pa: 101325.0           # used only while /tunnel/static_pressure is not published
    shutdown_timeout_s: 5.0
    abb:
      host: 192.168.1.1             # VFD_initialize.m (also the ATI Net F/T factory address)
      port: 502
      unit_id: 1
      ref1_per_rpm: 16.8            # VFD_set_RPM.m; CONFIRM: 20000 / parameter 1105 REF1 MAX
      accel_time_s: 20.0            # VFD_initialize.m writes 200 (0.1 s) to 2202/2203 every connect
      decel_time_s: 20.0
      max_rpm: 500.0                # the lab asks for confirmation above 500 rpm; flap refuses
      calibration_file: /data/tunnel/fan_calibration.yaml   # CONFIRM: measure it (README)
      timeout_s: 0.5
      start_timeout_s: 5.0
      step_s: 0.3                   # VFD_start.m pauses 0.3 s between 1150, 1030, 1151
      comm_fault_time_s: 0.0        # CONFIRM the drive model's 3018/3019, then set 3.0
