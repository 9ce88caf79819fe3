# The lab's test matrix as its preparation script populates it (Gissler & Breuer, "Flapping Wings
# Amplify Pitch Stability"). NOT the matrix the lab analysed: that is plans/paper.yaml (flapper.m's
# 47 angles, the "2 Hz v2" / "4 Hz v2" replicates, 6 m/s at 0-4 Hz). This variant is kept because
# it is the one whose count is the paper's 14,112, as the lab's public MATLAB code defines it (github.com/BreuerLab/wind-tunnel-Control-Daq, folder
# Flapperoo/Wind Tunnel Test): experiment preparation/populate_test_matrix.m (angles,
# frequencies, speeds, which (U, f) pairs are run), experiment preparation/numTrials.m (the
# count), data processing/robot_parameters/get_sampling_info.m (wingbeats per trial) and
# matlab scripts/run_trials.m + main.m (the procedure and the frequency order).
#
# The count, 14,112 trials (the number the paper reports):
#   angles       49 entries: -16:1.5:-12 (3) + -12:1:-8 (5) + -8:0.5:8 (33) + 8:1:12 (5)
#                + 12:1.5:16 (3). MATLAB's ranges share their end points, so -8, 8 and 12 appear
#                twice (46 distinct angles); the lab runs every row of its matrix and numTrials.m
#                counts 49, so here too those three angles are run twice (ids ...-r2).
#   frequencies  10: 0 (gliding), 0.1 (quasi-steady), 2 .. 5 Hz
#   wind speeds  5: 0 (wind off), 3, 4, 5, 6 m/s
#   bodies       3 (half, full, tail) x wings on / off (body-only replicates) = 6 rigs
#   numTrials.m: (49 x 10 x 5 - 2 x 49) x 6 = (2450 - 98) x 6 = 14,112
# The listed values alone multiply to 49 x 10 x 5 x 6 = 14,700: the lab leaves out two (U, f)
# sets ("- 2 x 49"). populate_test_matrix.m keeps a wind-on flapping case only when
# 0.1 < St < 0.5 (St = f * 0.257 m / U, its amplitude) and not (U = 6 and f = 5); at 6 m/s that
# drops 2 Hz (St 0.086) and 5 Hz, the two excluded below. (Its filter as written would also drop
# gliding and 0.1 Hz at every wind speed, 11,760 trials, but numTrials.m, the paper's count and
# its gliding slopes at 3-6 m/s, Fig. S3, say those were run: we follow numTrials.m.)
# Per rig: 10 (U = 0) + 10 + 10 + 10 (3, 4, 5 m/s) + 8 (6 m/s) = 48 (U, f) sets x 49 angles.
name: paper-populate
body_configs: [half, full, tail]
wings: [true, false]
wind_speeds_mps: [0, 3.0, 4.0, 5.0, 6.0]
# the lab's run order at each angle (main.m; shuffled so drift does not follow frequency);
# main.m then repeats 2 and 4 Hz as checks, which are not part of the 14,112 and are left out
frequencies_hz: [3.5, 4.0, 3.75, 2.0, 3.0, 0, 0.1, 2.5, 4.5, 5.0]
angles_deg:
  - {from: -16, to: -12, step: 1.5}
  - {from: -12, to: -8, step: 1}
  - {from: -8, to: 8, step: 0.5}
  - {from: 8, to: 12, step: 1}
  - {from: 12, to: 16, step: 1.5}     # 12, 13.5, 15 (MATLAB's 12:1.5:16 stops at 15)
duplicate_angles: repeat
exclude:
  - {wind_speed_mps: 6.0, frequency_hz: 2.0, reason: 'St 0.086 < 0.1 (populate_test_matrix.m)'}
  - {wind_speed_mps: 6.0, frequency_hz: 5.0, reason: 'not obtainable (populate_test_matrix.m)'}
n_wingbeats:            # get_sampling_info.m: 180 wingbeats, 12 at f <= 0.5 Hz
  default: 180
  slow: 12
  slow_max_hz: 0.5
gliding_window_s: 10.0
# outermost first: swap bodies and wings as rarely as possible, then the wind speed (one tunnel
# run per speed, as the lab did), then the angle (a wind-off tare at each), then the frequency
order: [body_config, wings, wind_speed, angle, frequency]
settle:
  wind_s: 10.0
  pitch_s: 3.0
  wingbeat_s: 5.0
  tare_s: 5.0           # run_trials.m: offset_duration = 5 s (tares and wind-on offsets)
  resume_s: 10.0
  rig_change_s: 5.0
tare:
  when: new_angle       # run_trials.m: wind off, tare, wind on, at every angle
  post_trial: false
  drift_offsets: wind_on   # run_trials.m: offsets before and after each trial with the wind on, wings parked
drift:
  max_force_n: 0.05
  max_torque_nm: 0.005
  max_dcm: 0.01         # C_M,LE changes by about 0.027 per degree: 0.01 is well under one degree's worth
  max_dcl: 0.03
  policy: repeat
  max_repeats: 1
  correct: none         # the lab reported drift but did not correct it; `linear` corrects offline
suspenders:
  wind_band_mps: 0.3
  sensor_stale_s: 3.0
  max_trips_per_trial: 3
estimate:
  wind_ramp_mps_per_s: 0.5
  pitch_rate_deg_per_s: 4.0   # run_trials.m waits |delta alpha| / 4 + 1 s for the MPS
  wingbeat_ramp_hz_per_s: 3.0 # run_trials.m: acc = 3 revolutions / s^2
  tare_s: 5.0
  rig_change_s: 600.0      # an operator swapping bodies or removing the wings
early_stop: false
