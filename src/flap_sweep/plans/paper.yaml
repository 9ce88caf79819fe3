# The matrix the lab analysed (Gissler & Breuer, "Flapping Wings Amplify Pitch Stability"), as the
# lab's analysis code reads its recorded files (github.com/BreuerLab/wind-tunnel-Control-Daq,
# folder Flapperoo/Wind Tunnel Test/data analysis): flapper.m lists the angles, frequencies and
# speeds of the recorded data, compareStabilityUI.m which (U, f) sets enter the stability figures.
# The populate-script variant (populate_test_matrix.m, the paper's count 14,112) is
# plans/paper-populate.yaml.
#
#   angles       47, flapper.m's [-16:1.5:-13 -12:1:-9 -8:0.5:8 9:1:12 13:1.5:16]: symmetric,
#                +-16 deg as Table 1, every angle once
#   frequencies  flapper.m: 0 (gliding), 0.1 (quasi-steady), 2, 2.5, 3, 3.5, 3.75, 4, 4.5, 5 Hz and
#                the replicates "2 Hz v2", "4 Hz v2" (2 and 4 Hz again at every angle, after the
#                others, as main.m runs them). Here 2.0 and 4.0 are listed twice with
#                duplicate_frequencies: repeat: the second run of each is a replicate set, trial
#                ids ending -v2; flap-analyze keeps it out of the stability sets (as the lab's
#                freqs(1:end-2) does) and reports its repeatability against the first run.
#   wind speeds  0 (wind off), 3, 4, 5, 6 m/s
#   6 m/s        compareStabilityUI.m: freqs(1:end-4), i.e. 0, 0.1 and 2-4 Hz; 4.5 and 5 Hz are the
#                sets left out (St 0.104-0.209 at 6 m/s; the populate script drops 2 and 5 Hz
#                instead). The code does not say whether the v2 runs were made at 6 m/s (the same
#                freqs(1:end-4) would drop them); they are left out there.
#   bodies       3 (half, full, tail) x wings on / off (body-only replicates) = 6 rigs
# Per rig: 12 (U = 0) + 12 + 12 + 12 (3, 4, 5 m/s) + 8 (6 m/s) = 56 (U, f) sets x 47 angles
#   = 2,632; x 6 rigs = 15,792 trials, of which 4 x 2 x 47 x 6 = 2,256 are the v2 replicates
#   (13,536 without them; the paper's 14,112 counts the populate script's 49-row matrix).
name: paper
body_configs: [half, full, tail]
wings: [true, false]
wind_speeds_mps: [0, 3.0, 4.0, 5.0, 6.0]
# the lab's run order at each angle (main.m; shuffled so drift does not follow frequency), then
# the 2 and 4 Hz replicates
frequencies_hz: [3.5, 4.0, 3.75, 2.0, 3.0, 0, 0.1, 2.5, 4.5, 5.0, 2.0, 4.0]
duplicate_frequencies: repeat
angles_deg:
  - {from: -16, to: -13, step: 1.5}   # -16, -14.5, -13
  - {from: -12, to: -9, step: 1}
  - {from: -8, to: 8, step: 0.5}
  - {from: 9, to: 12, step: 1}
  - {from: 13, to: 16, step: 1.5}     # 13, 14.5, 16
exclude:
  - {wind_speed_mps: 6.0, frequency_hz: 4.5, reason: 'compareStabilityUI.m: freqs(1:end-4) at 6 m/s'}
  - {wind_speed_mps: 6.0, frequency_hz: 5.0, reason: 'compareStabilityUI.m: freqs(1:end-4) at 6 m/s'}
  - {wind_speed_mps: 6.0, replicate: 2, reason: 'no v2 sets at 6 m/s in the analysis (freqs(1:end-4))'}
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
