# recorder: ROS parameters (ros2 run atlantis_gnc recorder --ros-args --params-file params/recorder.yaml -p output:=bags/pass1)
/**/recorder:
  ros__parameters:
    output: ""                   # bag directory to create; required
    storage: mcap                # mcap or sqlite3: both readable after a crash (SIGKILL, power loss)
    topics:                      # relative names are in the boat's namespace (/atlantis by default)
      - track_error
      - rudder/command
      - gps/fix
      - gps/velocity
      - heading
      - rudder/angle
      - water_speed
    discovery_period_s: 0.5      # s (wall)
    queue_depth: 1000
    record_from_s: 0.0           # s: messages stamped earlier are not written (the demo: 1.0 s of start-up); 0: all
    flush_period_s: 0.25         # s (wall): bag and metadata.yaml on the disk this often; a crash loses at most this
    max_bag_size_mb: 0.0         # MB (10^6 bytes) per storage file, then a new file in the bag; 0: never
    max_bag_duration_s: 0.0      # s (log time) per storage file, then a new file in the bag; 0: never
    max_held_messages: 100000    # held while the clock is not valid (use_sim_time, no /clock yet), then the oldest dropped
