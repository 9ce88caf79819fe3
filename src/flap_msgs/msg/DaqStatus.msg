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
# the device clock mapped onto the host timeline (issue 21; flap_daq.clock_model, docs/time.md)
float64 clock_drift_ppm         # device clock rate vs the host's [ppm] (+ = the device runs fast); NaN until fitted
float64 clock_offset_s          # mapped stamp minus the naive one (host clock at start + index / rate), newest sample [s]
float64 clock_latency_s         # median delay from a block's last sample (mapped) to its arrival [s]
float64 clock_residual_s        # rms of the arrival envelope about the clock fit [s]
bool clock_model                # false: stamps are the naive start reading + index / rate (clock.model:=false)
float64 clock_slew_s            # correction still being slewed into the stamps (fit minus mapped) [s]
uint32 clock_steps              # host clock steps seen since start
string clock_event              # the latest clock event (host step, drift beyond clock.max_drift_ppm), "" if none
float64 measured_rate_hz        # device samples per second of host time (sample_rate_hz corrected by the drift)
string trigger_channel          # the analog input recorded as the hardware trigger ("" = none)
string pitot_channel            # the analog input read as the pitot transducer ("" = none)
