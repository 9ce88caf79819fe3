# Brackets the averaging window of a trial on /sweep/events.
uint8 START=0
uint8 END=1
uint8 ABORT=2
std_msgs/Header header  # stamp = the instant the window opens (START) or closes (END)
uint8 event
string sweep_id
TrialSpec spec
