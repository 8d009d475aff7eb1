# plant_sim: ROS parameters of the simulated boat
/**:
  ros__parameters:
    speed_factor: 10.0           # sim seconds per wall second
    wall_tick_s: 0.01            # s, wall-clock period of the integration timer
    origin_latitude_deg: 36.8    # deg, Monterey Bay
    origin_longitude_deg: -121.8
    initial_east_m: 0.0
    initial_north_m: 0.0
    initial_yaw_deg: 0.0
    cruise_speed_mps: 2.0        # m/s, trolling motor
    current_east_mps: 0.0
    current_north_mps: 0.0
    gps_error_std_m: 0.36        # m, slowly varying DGPS error (the paper's navigation sensor error)
    seed: 0
    gps_period_s: 0.1            # s
    sensor_period_s: 0.05        # s
    true_state_period_s: 0.1     # s
    command_timeout_s: 0.5       # s, sim time
