# One trial of a sweep: what the rig is set to while a window is recorded.
string trial_id
string body_config      # "half" | "full" | "tail" | ...
bool wings_attached     # false: body-only replicate for body subtraction
float64 wind_speed_mps  # freestream speed U [m/s]
float64 frequency_hz    # 0 = gliding, wings held at midstroke [Hz]
float64 pitch_rad       # body pitch = geometric angle of attack, nose-up positive [rad]
uint32 n_wingbeats      # wingbeats to average (180 in the paper); 0 when gliding
float64 duration_s      # window length for gliding trials [s]
