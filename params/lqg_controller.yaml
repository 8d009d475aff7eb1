# lqg_controller: ROS parameters
/**/lqg_controller:
  ros__parameters:
    controller_file: ""          # written by atlantis-design; required
    stale_after_s: 0.5           # s, an older track error (or none for this long) gives the hold command
    cross_track_limit_m: 5.0     # m, larger cross-track errors are clipped to this before the controller
    turn_rudder_angle_deg: 15.0  # deg, rudder held during the open-loop turns between lines
    max_gap_periods: 3           # GNC periods without a measurement predicted through before the estimator resets
    actuator_timeout_s: 0.5      # s, the actuator keeps the last command this long (the DBC's contract)
