# The lab's rig (Gissler & Breuer; BreuerLab/wind-tunnel-Control-Daq, Flapperoo/), in ROS 2
# --params-file format (installed as share/flap_sweep/config/lab_rig.yaml, used by lab_rig.launch.py;
# config/lab_rig.yaml at the repository root points here):
#   ros2 run flap_motor motor_node --ros-args --params-file config/lab_rig.yaml
# Values from the lab's code; what it leaves open is listed in README.md under "confirm on the rig".
# Keys are /**/<node>: the values apply in any namespace (ros2 launch ... namespace:=rig1).
/**/daq_node:
  ros__parameters:
    backend: nidaqmx                # NI USB-6341 reading the ATI Gamma IP65's six gauge voltages
    sample_rate_hz: 9000.0          # ForceTransducer.m
    cal_file: /data/tunnel/FT43243-gamma-ip65-SI-65-5.cal   # CONFIRM: the cell's own .cal (FT43243 = 5 V calibration)
    nidaqmx:
      device: Dev1
      channels: ai0:5               # Fx, Fy, Fz, Tx, Ty, Tz gauges
      terminal_config: differential
      range_v: 5.0                  # the .cal's OutputRange 10 is the span: +-5 V
    # /ft/wrench stays in the sensor's axes; the mounting (rig.sensor_rpy_rad below) rotates it.
/**/motor_node:
  ros__parameters:
    backend: galil
    pitch_backend: akd
    kinematics: fourbar
    max_frequency_hz: 5.0
    acceleration_hzps: 3.0            # the lab: AC = DC = 3 x 51200 counts/s^2
    estop_deceleration_hzps: 10.0
    pitch_settle_s: 3.0               # the lab waited 3 s after each pitch move
    watchdog_timeout_s: 2.0
    galil.host: 192.168.1.20          # the lab code (run_trials.m); confirm on the rig
    galil.port: 23
    galil.axis: B
    galil.configure: true
    galil.mt: -2.0
    galil.ag: 2
    galil.au: 9.0
    galil.lc: 1
    galil.ks: 16.0
    galil.yb: 200
    galil.counts_per_rev: 51200.0     # 200 steps x 256 microsteps (AMP-43547)
    galil.gear_ratio: 1.0
    galil.top_counts: 0.0             # confirm on the rig: step count at the top of the stroke
    galil.encoder_counts_per_wingbeat: 0.0
    galil.estop_input: 0              # confirm on the rig: no e-stop input is wired in the lab's code
    galil.estop_active_low: true
    galil.trigger_output: 1           # flapping_commands.dmc: SB 1 / CB 1 around the window; wired
                                      # to the DAQ's AI6 (recording it there is daq_node's side)
    galil.motion_lease_s: 0.0         # 0 = watchdog_timeout_s: the axis stops by itself within
                                      # 2 s + f / (2 a) if motor_node dies (docs/rig.md)
    akd.host: 192.168.1.202
    akd.port: 502
    akd.unit_id: 1
    akd.counts_per_deg: 477611.84     # 16 x 29850.74
    akd.offset_counts: 52238083.0
    akd.velocity_rpm: 100.0
    akd.accel_rpmps: 1000.0
    akd.tolerance_deg: 0.05
    akd.timeout_s: 30.0
    akd.disable_while_measuring: true # Pitch_disable.m before the tare and trial (run_trials.m)
# tunnel_node: values from the lab's Flapperoo/VFD/*.m; items marked CONFIRM are not known from it.
/**/tunnel_node:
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
      comm_fault_time_s: 3.0        # 3018 COMM FAULT FUNC = 1 (FAULT), 3019 = 3 s, read back at
                                    # connect: if tunnel_node dies the drive trips within 3 s (+ the
                                    # coast-down); a drive that refuses them is a WARN (docs/rig.md)
/**/recorder_node:
  ros__parameters:
    storage: mcap
    fsync: true            # a night's data: flush segments to disk, not only to the page cache
/**/analysis_node:
  ros__parameters:
    input: block
/**/sweep_node:
  ros__parameters:
    rig_mode: operator     # wings on/off and body changes are done by hand, confirmed on /sweep/confirm_rig_change
# The rig's own configuration, for every node that uses it (motor_node publishes it as the URDF on
# /robot_description and /tf_static; sweep_node puts it in /rig/description for the analysis).
# The cell is yawed about 205 deg in the body (cable downstream): measure the mounting once with
# plans/mounting.yaml and `flap-analyze BAG --mounting`, then put the printed angles here (left at
# identity [0, 0, 0] until then). A plan's rig: sensor_rpy_rad still overrides it, with a warning.
# Signs: docs/interfaces.md "Frames and signs". (Last in the file: a /** section before a node's
# own section would make the file's node values win over `-p` overrides on the command line.)
/**:
  ros__parameters:
    rig.sensor_rpy_rad: [0.0, 0.0, 0.0]   # ft_sensor in body: roll, pitch, yaw (REP 103) [rad]
    rig.sensor_xyz_m: [0.0, 0.0, 0.0]     # ft_sensor centre in body (origin on the pitch axis) [m]
