# The paper's matrix (plans/paper.yaml: the same sets, the same 47 angles, the same wingbeat
# counts as the most a window takes) run as a protocol that spends the tunnel on measurement
# (issue 27; docs/tunnel-time.md has the table of where the hours go and the first-night checks).
# `flap-plan --compare plans/paper.yaml plans/paper-fast.yaml` prints both side by side;
# analyse with `flap-analyze BAGS --out DIR --drift-chain --gravity-model`.
#
# What changes, what each change assumes, and how the night's own data check it:
#   tare.when: model,  No wind-off tare at every angle (the lab's fan ramp down and up at each of
#   model_scope:       1410 angles). One tare per rig and wind speed, always at the rig's
#   wind_speed         reference angle (its first, -16 deg), fan off, wings still. Two things the
#                      per-angle tare did are done offline instead:
#                      - gravity: the change of the payload's weight with alpha is subtracted from
#                        a gravity/mounting model fitted on the rig's wind-off still sweep (U = 0,
#                        f = 0: already in the matrix), the fit of `flap-analyze --mounting`
#                        (`--gravity-model`). ASSUMES a rigid mount: with the wind off and the
#                        wings parked only the weight changes with alpha. CHECKED: the model's
#                        residual and its leave-one-out residual at every still angle (what a tare
#                        there reads against what the model predicts) are in summary.md; a load
#                        the model cannot explain is a problem line.
#                      - drift: followed along the chain of wind-on offsets (`--drift-chain`):
#                        consecutive offsets at one angle differ by the drift alone. ASSUMES the
#                        drift rate does not jump during a pitch move (seconds). CHECKED: each
#                        chain's length, the drift it followed and the RMS of its links are
#                        reported; the drift check (after vs before offsets, every trial) runs as
#                        in the lab's protocol.
#   share_offsets      A trial's after-offsets are the next trial's before-offsets when nothing
#                      moved in between (same rig, U, alpha; wings parked): one 5 s offset, both
#                      roles. The drift check sees the same numbers as with two.
#   order, serpentine  Angle outside frequency within one wind speed (the lab's order), the fan
#                      held at each speed for its whole angle sweep; the angle loop reverses at
#                      every other speed (no 32 deg move back). ASSUMES no direction-dependent
#                      mount hysteresis; the slope table of two speeds swept opposite ways shows it.
#   stop               Each flapping window stops at the first whole wingbeat (>= 30, <= 180)
#                      where the SE of its running cycle-averaged C_M (serial correlation
#                      accounted for, flap_analysis.stopping) is at most the target: a moment SE
#                      of 2.5e-4 N m, half the per-trial offset scatter flap-plan's noise model
#                      assumes (5e-4 N m), written as se_cm at each wind speed (2.5e-4 N m / (q S c)).
#                      ASSUMES the trial-to-trial scatter is at least the within-window SE at 180
#                      wingbeats (more wingbeats then shrink what the slope does not suffer from).
#                      CHECKED: flap-analyze's per-trial cm_le_std and n_wingbeats_used, and the
#                      set residuals. LIVE: analysis_node publishes /analysis/window_stop and
#                      sweep_node ends the window there (it needs analysis_node running; without
#                      it every window runs to max_wingbeats; docs/tunnel-time.md).
#   settles            2 s after spin-up (wingbeat_s) and 2 s after spin-down (wings_s) instead of
#                      the lab's 5 s each. After spin-up: ASSUMES the flow and the rig reach their
#                      periodic state within the ramp and 2 s more (4-10 wingbeats at 2-5 Hz; the
#                      air crosses the chord in ~30 ms). CHECKED: flap-analyze's settle check
#                      (settle_z per trial in trials.csv, the night's mean in summary.md): the
#                      first 5 wingbeats of every window against the rest; a transient shifts
#                      them the same way in every trial and becomes a problem line ("lengthen
#                      settle.wingbeat_s"). After spin-down: ASSUMES what the mount still rings
#                      2 s after the wings park averages out over the 5 s offset (a ringing at
#                      the mount's natural frequency, tens of Hz) or, whatever is left, is the
#                      same in every offset (each is taken the same 2 s after a spin-down), so it
#                      cancels in after - before. CHECKED: the drift check and the drift chain's
#                      link RMS, which a ringing that differs from offset to offset would raise.
name: paper-fast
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
# outermost first: swap bodies and wings as rarely as possible, then the wind speed (the fan
# holds it), then the set (U, f), then the angle, in a serpentine
order: [body_config, wings, wind_speed, angle, frequency]
serpentine: true
settle:
  wind_s: 10.0
  pitch_s: 3.0
  wingbeat_s: 2.0       # the lab's 5 s, shortened: see settles above (checked by flap-analyze)
  wings_s: 2.0          # after spin-down, before the after-offsets (the lab waits its 5 s offset time)
  tare_s: 5.0           # run_trials.m: offset_duration = 5 s (tares and wind-on offsets)
  resume_s: 10.0
  rig_change_s: 5.0
tare:
  when: model           # one tare per rig and wind speed at the reference angle; gravity offline
  model_scope: wind_speed
  share_offsets: true   # a trial's after-offsets are the next one's before-offsets at the same angle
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
stop:                 # the first rule matching a set wins; targets = 2.5e-4 N m / (q S c)
  - {wind_speed_mps: 0, se_moment_nm: 2.5e-4, min_wingbeats: 30, max_wingbeats: 180}
  - {wind_speed_mps: 3.0, se_cm: 0.0093, min_wingbeats: 30, max_wingbeats: 180}
  - {wind_speed_mps: 4.0, se_cm: 0.0052, min_wingbeats: 30, max_wingbeats: 180}
  - {wind_speed_mps: 5.0, se_cm: 0.0033, min_wingbeats: 30, max_wingbeats: 180}
  - {wind_speed_mps: 6.0, se_cm: 0.0023, min_wingbeats: 30, max_wingbeats: 180}
