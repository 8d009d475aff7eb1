# Rudder angle sensor.
std_msgs/Header header
float64 angle_rad               # positive turns the boat to port
