# Extra analog inputs acquired with the F/T samples on the same device sample clock (issue 21):
# the hardware trigger (the Galil's output wired to an AI) and the pitot transducer. Sample k of
# channel c is volts[k * len(channels) + c]; it has device index first_index + k and host stamp
# header.stamp + round(k * 1e9 / sample_rate_hz), the stamp of the /ft/wrench sample of that index.
std_msgs/Header header          # stamp = host stamp of the first sample (frame_id = ft_sensor)
float64 sample_rate_hz          # [Hz] on the host timeline (as WrenchBlock.sample_rate_hz)
float64 device_rate_hz          # the device's nominal rate [Hz]
uint64 first_index              # device sample counter of the first sample
string[] channels               # role:input, e.g. "trigger:ai6", "pitot:ai7"
float32[] volts                 # [V], sample-major
