# A block of consecutive F/T samples (tared, SI, frame header.frame_id = ft_sensor).
# Sample k was taken at header.stamp + k / sample_rate_hz and has index first_index + k.
std_msgs/Header header          # stamp = time of the first sample in the block
float64 sample_rate_hz          # [Hz] on the host timeline: the device clock as mapped (issue 21)
uint64 first_index              # device sample counter of the first sample
float64[] fx                    # [N]
float64[] fy                    # [N]
float64[] fz                    # [N]
float64[] tx                    # [N m]
float64[] ty                    # [N m]
float64[] tz                    # [N m]
float64 device_rate_hz          # the device's nominal sample rate [Hz] (sample_rate_hz differs by the clock drift)
