# Cycle-averaged reduction of one trial (on /analysis/trial_result).
std_msgs/Header header
string sweep_id
TrialSpec spec
float64 strouhal                # St = 2 R sin(theta_m) f / U
uint32 n_wingbeats_used
float64 cl                      # cycle-averaged lift coefficient
float64 cd                      # cycle-averaged drag coefficient
float64 cm_le                   # cycle-averaged pitch moment coefficient about the LE
float64 cl_std                  # std across wingbeats
float64 cd_std
float64 cm_le_std
bool body_subtracted
bool valid                      # false: the trial could not be reduced (see message)
string message
