# One trial of a sweep: what the rig is set to while a window is recorded.
string trial_id
string body_config      # "half" | "full" | "tail" | ...
bool wings_attached     # false: body-only replicate for body subtraction
float64 wind_speed_mps  # freestream speed U [m/s]
float64 frequency_hz    # 0 = gliding, wings held at midstroke [Hz]
float64 pitch_rad       # body pitch = geometric angle of attack, nose-up positive [rad]
uint32 n_wingbeats      # wingbeats to average (180 in the paper); 0 when gliding
float64 duration_s      # window length for gliding trials [s]
# The set's stopping rule (issue 27; plan `stop`), sent in START: the live analysis ends the
# window at the first whole wingbeat >= stop_min_wingbeats whose running SE is at most the
# target, at stop_max_wingbeats at the latest. stop_max_wingbeats 0 = no rule (run n_wingbeats).
float64 stop_se_cm          # target SE of the running C_M_LE; 0 = none (use stop_se_moment_nm)
float64 stop_se_moment_nm   # target SE of the running pitch moment [N m] (wind-off sets); 0 = none
uint32 stop_min_wingbeats
uint32 stop_max_wingbeats   # <= n_wingbeats; 0 = no stopping rule
