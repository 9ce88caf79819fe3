# The short demo of `make demo` on the simulated rig: two wind speeds, gliding + two flapping
# frequencies, five angles, body-only replicates, few wingbeats, short settles (~2.5-3 min).
# The time assumes the fast sim actuators flap-demo starts: tunnel_node sim.tau_s 0.5, motor_node
# acceleration_hzps 5 and pitch_rate_degps 20 (the node defaults, a 2 s fan time constant and
# 2 Hz/s, are realistic and make this plan about twice as long).
name: demo
body_configs: [half]
wings: [true, false]
wind_speeds_mps: [3.0, 5.0]
frequencies_hz: [0, 3.0, 5.0]
angles_deg: [-8, -4, 0, 4, 8]
n_wingbeats: 5
gliding_window_s: 1.0
# outermost first; every tare needs the wind off, so the angle is outside the wind speed
order: [body_config, wings, angle, wind_speed, frequency]
serpentine: true                  # 0,3,5 Hz at 3 m/s, then 5,3,0 Hz at 5 m/s: fewer spin changes
spin_down_between_trials: false   # go straight from one frequency to the next at an angle
settle:
  wind_s: 0.3
  pitch_s: 0.1
  wingbeat_s: 0.2
  tare_s: 0.1
  resume_s: 1.0
  rig_change_s: 0.2
tare:
  when: new_angle       # wind off, wings still, at each new angle (the paper's rule)
  post_trial: false     # the paper's post-trial offsets would add two wind ramps per trial
estimate:               # the fast sim actuators above
  wind_ramp_mps_per_s: 2.0
  pitch_rate_deg_per_s: 20.0
  wingbeat_ramp_hz_per_s: 5.0
  tare_s: 0.5
  rig_change_s: 0.2
  overhead_s: 0.1
