# The F/T offsets just before and just after one trial's window (sweep_node, /sweep/drift_offsets),
# sent when the trial is completed: the sweep's drift check used them, and the offline analysis
# (flap_analysis.drift_correction) can remove the drift linearly in time between them.
# Offsets are [fx fy fz tx ty tz] in the sensor's axes [N, N m]. method "wind_off": the tares
# (/ft/tare_offsets) before and after the trial, raw sensor offsets; "wind_on": the mean tared load
# with the wind on and the wings parked (the lab's protocol). Either way after - before is the drift.
std_msgs/Header header     # stamp = when the record was sent
string sweep_id
string trial_id
string method              # "wind_off" | "wind_on"
string correct             # the plan's drift.correct: "none" | "linear"
bool accepted              # false: the drift exceeded the threshold and the trial is redone
int64 before_ns            # when the before offsets were taken (tare instant / middle of the mean)
float64[6] before
int64 after_ns
float64[6] after
