# Rudder slew-rate command to the rudder actuator (the control input u of eq. 22).
std_msgs/Header header

uint8 MODE_CONTROL = 0          # a controller's command
uint8 MODE_HOLD = 1             # safe command: hold the rudder where it is (rate 0)
uint8 MODE_OPEN_LOOP = 2        # feed-forward or pilot command (turns, identification)
uint8 MODE_SAFE = 3             # failsafe: the bridge drives the rudder toward centre at a bounded rate from its measured angle (rudder_rate_rad_s is ignored)
uint8 mode

float64 rudder_rate_rad_s       # commanded slew rate, positive turns the boat to port
bool saturated                  # true when the rate was clipped at the actuator limit
