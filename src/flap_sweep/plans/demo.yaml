# The short demo of `make demo` on the simulated rig (~2.5 min of sweep): two wind speeds,
# gliding + two flapping frequencies, five angles, body-only replicates, few wingbeats.
name: demo
body_configs: [half]
wings: [true, false]
wind_speeds_mps: [3.0, 5.0]
frequencies_hz: [0, 3.0, 5.0]
angles_deg: [-8, -4, 0, 4, 8]
n_wingbeats: 6
gliding_window_s: 1.0
order: [body_config, wings, angle, wind_speed, frequency]
spin_down_between_trials: false   # go straight from one frequency to the next at an angle
settle:
  wind_s: 0.5
  pitch_s: 0.2
  wingbeat_s: 0.3
  tare_s: 0.2
  resume_s: 1.0
  rig_change_s: 0.5
tare:
  when: new_angle       # wind off, at each new angle (the paper's rule)
  post_trial: false     # the paper's post-trial offsets would add a wind ramp per trial
estimate:
  wind_ramp_mps_per_s: 2.0
  pitch_rate_deg_per_s: 20.0
  wingbeat_ramp_hz_per_s: 5.0
  tare_s: 0.3
  rig_change_s: 1.0
  overhead_s: 0.05
