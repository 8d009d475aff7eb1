# Error of the boat relative to its active line, published by line_guidance at
# the GNC rate (5 Hz). Frame: local East-North-Up tangent plane anchored at the
# line's start point A. Paper eq. (22) states and their speed-normalized forms
# (eq. 26-28).
std_msgs/Header header          # stamp: time of the GPS fix the error came from

uint32 line_id                  # id of the active line (Line.id)
bool valid                      # false: no fix, stale or non-finite inputs; values below are not usable
string invalid_reason           # why valid is false ("" when valid)

uint8 PHASE_TRACKING = 0        # on a line: the controller regulates Y, psi
uint8 PHASE_TURNING = 1         # open-loop feed-forward turn onto line_id
uint8 PHASE_DONE = 2            # mission finished (or none given): hold the rudder
uint8 phase
float64 turn_direction          # while turning: +1 to port, -1 to starboard

float64 cross_track_m           # Y: signed distance to the line, positive to port (left of A->B)
float64 azimuth_error_rad       # psi: course over ground minus line azimuth, wrapped to (-pi, pi], positive counter-clockwise
float64 along_track_m           # distance travelled along A->B from A
float64 line_length_m           # length of A->B
float64 speed_mps               # speed over ground V
float64 rudder_angle_rad        # delta: last rudder angle, positive turns the boat to port

# Speed-normalized outputs used by the identified model and the LQG (eq. 26-28):
# with speed floor V_n = max(V, speed_floor_mps).
uint8 NORMALIZATION_NONE = 0    # Y, psi as they are
uint8 NORMALIZATION_EXACT = 1   # Y / V_n^2 [s^2/m], psi / V_n [s/m]: removes V exactly
uint8 NORMALIZATION_PAPER = 2   # Y / V_n [s], psi / V_n [s/m]: as printed in the paper
uint8 normalization
float64 normalization_speed_mps # V_n actually used
float64 cross_track_normalized  # Y over the normalization, units per `normalization`
float64 azimuth_error_normalized # psi / V_n [s/m]
uint8 SOURCE_GPS = 0            # cross-track and azimuth error from this step's fix
uint8 SOURCE_DEAD_RECKONING = 1 # no usable fix: cross-track dead-reckoned from heading and hull speed since the last good fix, psi from the heading
uint8 position_source
float64 fix_lost_s              # time since the last good fix, s (0 with SOURCE_GPS)
float64 yaw_rate_rad_s          # yaw rate of this step's heading sample, rad/s, positive counter-clockwise
uint32 outliers_rejected        # fixes rejected as unreachable from the last good one, since start
