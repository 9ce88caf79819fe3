# Health of the F/T acquisition, about once a second on /ft/status.
std_msgs/Header header
string backend                  # "sim" | "nidaqmx" | "netft"
string sensor_serial
float64 sample_rate_hz          # configured rate [Hz]
float64 effective_rate_hz       # measured over the last status period [Hz]
uint64 samples_total            # samples published since start
uint64 samples_dropped          # gaps in the device sample counter / RDT sequence
bool saturated                  # any axis above saturation_fraction of its rated range
float64[6] load_fraction        # |value| / rated max per axis (Fx Fy Fz Tx Ty Tz), last period
bool ok                         # backend streaming without fault
string message
