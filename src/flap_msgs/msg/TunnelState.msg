# Freestream state of the wind tunnel.
std_msgs/Header header
float64 wind_speed_mps          # measured freestream speed U [m/s]
float64 air_density_kgpm3       # air density rho [kg/m^3]
float64 wind_speed_setpoint_mps # commanded freestream speed [m/s]
float64 temperature_k           # air temperature [K]
float64 pressure_pa             # static pressure [Pa]
bool at_setpoint                # speed within the tunnel's band of the setpoint
string wind_speed_source        # what wind_speed_mps is: pitot | speed (the tunnel's measured speed) | operator (a
                                # reading typed in) | operator_setpoint (confirmed, not read) | sim |
                                # setpoint (operator_setpoint and setpoint: NOT measured)
string air_density_source       # measured | parameters | measured_temperature | measured_pressure
string fault                    # empty when healthy; else why wind_speed_mps is NaN or the fan stopped
