# line_guidance: ROS parameters (ros2 run atlantis_gnc line_guidance --ros-args --params-file params/line_guidance.yaml)
/**:
  ros__parameters:
    gnc_period_s: 0.2            # s, the paper's 5 Hz GNC computer
    stale_after_s: 0.5           # s, older GPS data make the track error invalid
    speed_floor_mps: 1.0         # m/s, lower bound of the normalizing speed (eq. 26-27)
    normalization: exact         # exact (Y/V^2, psi/V), paper (Y/V, psi/V) or none
    min_course_speed_mps: 0.3    # m/s, below it the hull heading gives the course
    turn_capture_deg: 20.0       # deg, a turn ends within this of the next line's azimuth
    lines: [0.0]                 # lat_a, lon_a, lat_b, lon_b per line (deg); [0.0] waits for /atlantis/set_mission
    loop: false
