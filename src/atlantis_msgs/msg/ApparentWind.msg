# Anemometer at the masthead: apparent wind.
std_msgs/Header header
float64 speed_mps
float64 angle_rad               # direction the wind comes from, relative to the bow, positive to port, (-pi, pi]
