# Geometry used to reduce the data (latched, transient local, on /rig/description).
float64 chord_m                 # c = 0.10 [m]
float64 span_m                  # single wing span l = 0.25 [m]
float64 tip_radius_m            # R = 0.313, wing tip to flapping axis [m]
float64 amplitude_rad           # theta_m = pi/6 [rad]
float64 wing_area_m2            # S = 2 c l [m^2]
float64 le_offset_m             # sensor centre to leading edge along x = 0.063 [m]
string sensor_serial
float64[3] sensor_rpy_rad
