# Brackets the averaging window of a trial on /sweep/events.
uint8 START=0
uint8 END=1
uint8 ABORT=2
std_msgs/Header header  # stamp = the instant the window opens (START) or closes (END)
uint8 event
string sweep_id
TrialSpec spec
# END only: why the window ended. '' = it ran its n_wingbeats (or duration); 'stopped: ...' =
# its stopping rule ended it (issue 27) after end_wingbeats whole wingbeats, which the
# analysis then averages instead of n_wingbeats.
string end_reason
uint32 end_wingbeats        # whole wingbeats of a stopped window; 0 = not stopped
