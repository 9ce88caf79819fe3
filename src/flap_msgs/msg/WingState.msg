# State of the wingbeat motor and pitch arm (>= 100 Hz on /motor/state).
uint8 IDLE=0
uint8 RAMPING=1
uint8 RUNNING=2
uint8 FAULT=3
uint8 ESTOP=4
std_msgs/Header header
float64 theta_rad               # wing angle, + at top of stroke [rad]
float64 phase_rad               # wingbeat phase in [0, 2 pi), 0 at top of stroke [rad]
float64 frequency_hz            # measured wingbeat frequency [Hz]
float64 frequency_setpoint_hz   # commanded wingbeat frequency [Hz]
float64 frequency_rate_hzps     # current ramp rate d f / d t [Hz/s]; lets the DAQ sim extrapolate the phase exactly
float64 amplitude_rad           # stroke amplitude theta_m [rad]
string kinematics               # "sinusoid" | "fourbar": theta as a function of phase
float64 pitch_rad               # measured body pitch [rad]
float64 pitch_setpoint_rad      # commanded body pitch [rad]
uint64 wingbeat_index           # completed wingbeats since the motor started
uint8 mode
bool at_setpoint                # frequency and pitch settled at their setpoints
string fault                    # why the mode is FAULT or ESTOP, else empty
