# State of the line-tracking controller after one GNC step (eq. 30-31).
std_msgs/Header header          # stamp of the track error the step used

uint8 KIND_LQG = 0              # identified model, observer gain G, LQR gain K
uint8 KIND_KINEMATIC_LQR = 1    # full-state kinematic LQR (eq. 22-25)
uint8 kind

uint8 STATUS_ACTIVE = 0
uint8 STATUS_HOLD = 1           # invalid or stale input: safe command sent
uint8 STATUS_RESET = 2          # estimator reset (new line, or the innovation gate: see estimator_resets)
uint8 status
string status_message

uint32 line_id
float64[] measurement           # y: the outputs fed to the estimator (normalized as the model expects)
float64[] state_estimate        # x_hat after the update
float64[] innovation            # y - (C x_hat + D u) before the update
float64 rudder_rate_command_rad_s
bool saturated
uint8 FAILSAFE_NONE = 0
uint8 FAILSAFE_DEAD_RECKONING = 1   # fix lost or invalid: cross-track dead-reckoned from heading and hull speed
uint8 FAILSAFE_HEADING_HOLD = 2     # fix lost longer: hold the line's course on the heading sensor
uint8 FAILSAFE_CENTRE_RUDDER = 3    # rudder driven to centre at a bounded rate
uint8 FAILSAFE_MISSION_END = 4      # mission done: rudder centred, wing feathered
uint8 failsafe                      # the failsafe acting on this step
string failsafe_reason              # why ("" with FAILSAFE_NONE)
bool disturbances_frozen            # the disturbance estimates were held this step (a hold, or settling after one)
uint32 estimator_resets             # resets by the innovation gate since the node started (diagnostic events)
uint32 gated_fixes                  # fixes the innovation gate rejected since the node started
