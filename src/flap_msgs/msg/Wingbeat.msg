# One message per wingbeat, published as the wing passes the top of the stroke
# (theta = +theta_m). header.stamp is that instant, on the rig clock.
std_msgs/Header header
uint64 index            # wingbeat counter since the motor started
float64 period_s        # duration of the previous wingbeat [s]
