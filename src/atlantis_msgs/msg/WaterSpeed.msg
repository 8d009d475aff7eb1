# Hull (water) speed sensor.
std_msgs/Header header
float64 speed_mps
