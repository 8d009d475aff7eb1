# identification_pilot: ROS parameters (section 5.1 passes; replaces lqg_controller while identifying)
/**:
  ros__parameters:
    rudder_rate_deg_s: 25.0      # deg/s, the actuator's maximum slew rate
    rudder_limit_deg: 15.0       # deg, never slewed beyond (margin to the 25 deg stop for the loop delay)
    hold_min_s: 0.4              # s, shortest time between choices
    hold_max_s: 2.0              # s
    cross_track_excursion_m: 5.0 # m, scale of the bias back to the line
    azimuth_excursion_deg: 35.0  # deg
    turn_rudder_angle_deg: 15.0  # deg, rudder held in the turns between passes
    gnc_period_s: 0.2            # s
    seed: 0
