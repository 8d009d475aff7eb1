# The mission line_guidance flies, as it numbers its lines (the `lines` parameter's 1, 2, ... or
# SetMission's ids). Published transient local on `mission` at start and whenever a new mission
# becomes active (from the GNC step after SetMission accepted it), so a viewer that joins later
# gets the current one.
std_msgs/Header header          # stamp: when the mission became active (the step's fix time; 0 at start)
atlantis_msgs/Line[] lines
bool loop                       # start again from the first line after the last
