# lqg_controller: ROS parameters
/**/lqg_controller:
  ros__parameters:
    controller_file: ""          # written by atlantis-design; required
    stale_after_s: 0.5           # s, a track error older than this when it arrives is not used (the hold, then the safe command)
    track_error_timeout_s: 0.33  # s after the last track error's stamp: the safe command at once (a deadline timer, not a poll);
                                 # above a GNC period + line_guidance's fix_timeout_s (0.28 s), below two GNC periods (0.4 s)
    cross_track_limit_m: 5.0     # m, with governor_enabled false: larger cross-track errors are clipped to this before the controller
    # large signals (core/control/governor.py): a reference governor shapes the cross-track the LQR closes, so an
    # intercept from metres off keeps the rudder's rate limit without detuning the tracking design
    governor_enabled: true       # false: the clip above (the disturbance estimates frozen while clipped)
    governor_horizon_steps: 60   # GNC periods the governor predicts the loop over (12 s)
    governor_rudder_rate_fraction: 1.0   # of the design's rate limit, that the predicted command keeps
    governor_rudder_angle_max_deg: 15.0  # deg, the rudder angle the predicted intercept keeps (stops at 25)
    governor_azimuth_max_deg: 40.0       # deg, the largest intercept angle (azimuth error) predicted
    turn_rudder_angle_deg: 15.0  # deg, rudder held during the open-loop turns between lines
    max_gap_periods: 3           # GNC periods without a usable track error predicted through (the hold), then the safe command
    actuator_timeout_s: 0.3      # s, the actuator keeps the last command this long (the DBC's contract)
    # failsafe on a lost fix (dead-reckoned track errors from line_guidance), stages by the time since the last good fix
    on_fix_lost: dead_reckon     # first stage: dead_reckon | heading_hold | centre
    dead_reckoning_max_s: 2.0    # s, LQG on the dead-reckoned cross-track up to this (a dropout); then the heading hold
    heading_hold_max_s: 120.0    # s (since the fix was lost), heading hold up to this; then rudder centred, wing feathered
    heading_hold_lever_m: 0.0    # m, yaw lever of the heading hold's design; 0: from the controller's model
    heading_hold_natural_frequency_rad_s: 1.0  # rad/s, heading hold's closed-loop poles
    heading_hold_damping_ratio: 0.7
    heading_hold_rudder_angle_max_deg: 10.0    # deg, largest rudder angle the heading hold asks for
    heading_hold_rudder_time_constant_s: 0.4   # s, the rate command closes on the asked rudder angle this fast
    rudder_trim_time_constant_s: 20.0          # s, averaging of the rudder on GPS tracking, fed forward by the heading hold
    # innovation gate of the estimator's measurement update
    innovation_gate_cross_track_m: 2.0  # m, cross-track innovation beyond this: that output predicted, not measured
    innovation_gate_azimuth_deg: 30.0   # deg, the same for the azimuth
    innovation_gate_max_consecutive: 5  # gated steps in a row taken as a real change (estimator reset); 0: no gate
