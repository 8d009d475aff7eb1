# recorder: ROS parameters (ros2 run atlantis_gnc recorder --ros-args --params-file params/recorder.yaml -p output:=bags/pass1)
/**/recorder:
  ros__parameters:
    output: ""                   # bag directory to create; required
    storage: mcap                # mcap or sqlite3
    topics:
      - /atlantis/track_error
      - /atlantis/rudder/command
      - /atlantis/gps/fix
      - /atlantis/gps/velocity
      - /atlantis/heading
      - /atlantis/rudder/angle
      - /atlantis/water_speed
    discovery_period_s: 0.5      # s (wall)
    queue_depth: 1000
