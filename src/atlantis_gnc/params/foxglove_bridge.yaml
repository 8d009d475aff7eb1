# foxglove_bridge: ROS parameters (ros2 run atlantis_gnc foxglove_bridge --ros-args --params-file params/foxglove_bridge.yaml)
# Foxglove app: Open connection -> Foxglove WebSocket -> ws://localhost:8765; Layout -> Import from file ->
# foxglove/atlantis_layout.json.
/**/foxglove_bridge:
  ros__parameters:
    host: 127.0.0.1              # this machine only; 0.0.0.0 serves every network the machine is on
    port: 8765                   # Foxglove's default; 0: any free port (logged)
    server_name: atlantis
    lines: [0.0]                 # the mission line_guidance gets: lat_a, lon_a, lat_b, lon_b (deg) per line
    track_max_points: 2000       # GPS track points at most
    track_min_spacing_m: 1.0     # m between kept track points
    map_period_s: 1.0            # s of fix time between track / line updates
    rudder_angle_period_s: 0.1   # s between plotted rudder angles (the sensor sends 100 Hz)
    graph_period_s: 2.0          # s between looks at the ROS graph (every topic is a channel)
    subscribe_period_s: 0.1      # s at most between a client's subscription or service call and the relay acting on it
