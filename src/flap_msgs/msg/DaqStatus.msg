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
# health details (issues 11, 16); `saturated` above is true when either kind of saturation is
float64 min_rate_fraction       # ok = false while effective_rate_hz < this x sample_rate_hz
uint64 samples_acquired         # samples read from the device (published + publish_dropped)
uint64 samples_publish_dropped  # acquired but not published: the publisher fell a ring behind
uint64 samples_duplicate        # duplicate or reordered records dropped (Net F/T)
uint64 overruns                 # device buffer overruns / FIFO overflows (acquisition restarted)
uint64 stream_gaps              # discontinuities in the published sample index
bool gauge_saturated            # a gauge voltage near the end of its input range (nidaqmx)
float64[6] gauge_fraction       # peak |gauge V| / input range per gauge, last period (0: unknown)
uint32 sensor_status            # latest non-zero sensor status word (Net F/T); 0 = healthy
uint64 status_errors            # records that carried a non-zero sensor status word
