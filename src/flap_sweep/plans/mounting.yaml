# Sensor-mounting calibration (issue 11): a wind-off pitch sweep for `flap-analyze BAG --mounting`.
# Fan off, wings parked at midstroke (f = 0), the lab's 49 angles (denser within +-8 deg). The
# only load that changes with alpha is gravity, so the change of the cell's reading across the
# angles gives its orientation in the body frame (sensor_rpy_rad); the command prints the
# estimate, its residual and a ready rig.yaml line.
#
# Tare: the mounting fit needs the gravity change BETWEEN angles, so the cell must not be tared
# at every angle (that would remove the very signal). `tare.when: once` tares a single time, at
# the first trial's pitch (the first angle, -16 deg) with the fan off and the wings still, and
# keeps that tare for the whole run: readings start near zero and the fit, which eliminates any
# constant offset, sees the full gravity change.
name: mounting
body_configs: [half]
wings: [true]
wind_speeds_mps: [0.0]
frequencies_hz: [0]
angles_deg: [-16, -15, -14, -13, -12, -11, -10, -9,
             -8, -7.5, -7, -6.5, -6, -5.5, -5, -4.5, -4, -3.5, -3, -2.5, -2, -1.5, -1, -0.5,
             0, 0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4, 4.5, 5, 5.5, 6, 6.5, 7, 7.5, 8,
             9, 10, 11, 12, 13, 14, 15, 16]
gliding_window_s: 10.0        # 10 s still per angle: the mean's noise is far below the fit's need
order: [body_config, wings, wind_speed, frequency, angle]
tare:
  when: once                  # one tare, at the first angle
settle:
  pitch_s: 2.0                # let the arm stop ringing after each move
