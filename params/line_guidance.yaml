# line_guidance: ROS parameters (ros2 run atlantis_gnc line_guidance --ros-args --params-file params/line_guidance.yaml)
/**/line_guidance:
  ros__parameters:
    gnc_period_s: 0.2            # s, the paper's 5 Hz GNC computer; the GPS fix paces the step: a fix at least
    pace_tolerance_s: 0.05       #   gnc_period_s - pace_tolerance_s after the last pacing one (10 Hz GPS: every other fix)
    sample_tolerance_s: 0.005    # s, a sample stamped within this after the fix counts as taken with it
    velocity_max_age_s: 0.15     # s, each sample's age limit at the fix: older makes the track error invalid
    rudder_max_age_s: 0.05       # s
    heading_max_age_s: 0.05      # s
    frozen_after_s: 2.0          # s, a rudder angle or heading unchanged this long is frozen (invalid); 0: off
    sample_wait_timeout_s: 0.05  # s (wall), then the step goes with the samples it has (counted)
    speed_floor_mps: 1.0         # m/s, lower bound of the normalizing speed (eq. 26-27)
    normalization: exact         # exact (Y/V^2, psi/V), paper (Y/V, psi/V) or none
    min_course_speed_mps: 0.3    # m/s, below it the hull heading gives the course
    turn_capture_deg: 20.0       # deg, a turn ends within this of the next line's azimuth
    lines: [0.0]                 # lat_a, lon_a, lat_b, lon_b per line (deg); [0.0] waits for /atlantis/set_mission
    loop: false
