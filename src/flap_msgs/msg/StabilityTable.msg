# Every stability set the analysis node holds (latched on /analysis/stability_table), for monitors
# that join late; /analysis/stability carries only the sets that changed. Each slope's header
# stamp is when that set last changed, the same stamp its /analysis/stability message carried.
std_msgs/Header header
StabilitySlope[] slopes
