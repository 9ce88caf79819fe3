# The live analysis knows a window's answer (issue 27): /analysis/window_stop, one per stopped
# window. The sweep ends the window after the wingbeat mark stamped header.stamp.
std_msgs/Header header      # stamp = the /motor/wingbeat mark completing the last whole wingbeat
string sweep_id
string trial_id
uint32 n_wingbeats          # whole wingbeats averaged so far
float64 mean                # running cycle-averaged C_M_LE (unit 'cm_le') or pitch moment ('N m')
float64 se                  # its SE, serial correlation accounted for (flap_analysis.stopping)
float64 se_target           # the rule's target, same unit
string unit                 # 'cm_le' | 'N m'
string reason               # 'se_target' | 'max_wingbeats'
