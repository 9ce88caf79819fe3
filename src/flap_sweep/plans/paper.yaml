# The paper's full protocol (Gissler & Breuer, "Flapping Wings Amplify Pitch Stability").
# 49 angles -16..16 deg, 180 wingbeats per flapping trial, 10 s gliding windows, three body
# configurations, every trial replicated without wings (body subtraction), the sensor tared with
# the wind off at each new angle and offsets recorded before and after every trial.
# Four wind speeds (3..6 m/s; the paper's slowest is 3 m/s) and twelve frequencies (0 = gliding,
# the 0.1 Hz quasi-steady case, 0.5..5 Hz) give 4 x 12 x 49 x 3 x 2 = 14,112 trials, the count
# the paper reports. (The paper does not list the exact speeds and frequencies: these are a guess
# that matches the count.)
name: paper
body_configs: [half, full, tail]
wings: [true, false]
wind_speeds_mps: [3.0, 4.0, 5.0, 6.0]
frequencies_hz: [0, 0.1, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
angles_deg: {from: -16, to: 16, count: 49}
n_wingbeats: 180
gliding_window_s: 10.0
# outermost first: swap bodies and wings as rarely as possible, then the wind speed
order: [body_config, wings, wind_speed, angle, frequency]
settle:
  wind_s: 10.0
  pitch_s: 3.0
  wingbeat_s: 5.0
  tare_s: 2.0
  resume_s: 10.0
  rig_change_s: 5.0
tare:
  when: new_angle
  post_trial: true
drift:
  max_force_n: 0.05
  max_torque_nm: 0.005
  policy: repeat
  max_repeats: 1
suspenders:
  wind_band_mps: 0.3
  sensor_stale_s: 3.0
  max_trips_per_trial: 3
estimate:
  wind_ramp_mps_per_s: 0.5
  pitch_rate_deg_per_s: 5.0
  wingbeat_ramp_hz_per_s: 1.0
  tare_s: 1.0
  rig_change_s: 600.0      # an operator swapping bodies or removing the wings
early_stop: false
