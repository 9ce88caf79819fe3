# Pitch stability slope of one (body_config, U, f) set (on /analysis/stability).
std_msgs/Header header
string body_config
float64 wind_speed_mps
float64 frequency_hz
float64 strouhal
uint32 n_angles
float64 slope_per_rad           # d C_M_LE / d alpha [1/rad]
float64 slope_se_per_rad        # standard error of the slope [1/rad]
float64 intercept               # C_M_LE at alpha = 0
float64 qsbe_full_per_rad       # full QSBE prediction given a0 (NaN until a0 is known)
float64 qsbe_reduced_per_rad    # reduced QSBE prediction given a0
float64 x_ac_chord              # aerodynamic centre aft of the LE [chords]
float64 deviation_se            # (slope - qsbe_full) / slope_se
bool body_subtracted
bool se_target_met              # slope SE below the early-stop target: remaining angles may be skipped
