# Wing sail trim tail angle.
std_msgs/Header header
float64 tail_angle_rad
