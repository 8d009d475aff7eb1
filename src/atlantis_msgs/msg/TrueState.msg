# The simulated boat's true state, for scoring only. No GNC node subscribes to it.
std_msgs/Header header
float64 east_m                  # position in the simulator's ENU frame
float64 north_m
float64 latitude_deg
float64 longitude_deg
float64 yaw_rad                 # hull heading, ENU yaw
float64 yaw_rate_rad_s
float64 course_rad              # course over ground, ENU
float64 speed_over_ground_mps
float64 water_speed_mps         # speed through the water along the hull
float64 sway_mps                # lateral velocity through the water, positive to port
float64 rudder_angle_rad
float64 rudder_rate_rad_s
float64 wind_speed_mps          # true wind
