# Hull heading (compass sensor).
std_msgs/Header header
float64 yaw_rad                 # REP-103 yaw in the local ENU frame: 0 = east, positive counter-clockwise
float64 yaw_rate_rad_s          # rad/s, positive counter-clockwise
