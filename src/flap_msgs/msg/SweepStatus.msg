# Progress of the sweep (on /sweep/status, latched).
std_msgs/Header header
string sweep_id
string state                    # state-machine state, e.g. "SET_WIND", "RECORD", "PAUSED"
uint32 trial_index              # 0-based index of the current trial
uint32 n_trials
uint32 n_completed
TrialSpec spec                  # current trial
float64 eta_s                   # estimated time to the end of the sweep [s]
bool paused
string suspend_reason           # non-empty while a suspender holds the sweep
