# can_bridge: ROS parameters (ros2 run atlantis_can_bridge can_bridge --ros-args --params-file params/can_bridge.yaml)
/**/can_bridge:
  ros__parameters:
    interface: socketcan         # python-can interface; socketcan on the boat
    channel: can0
    bitrate: 1000000             # bit/s (socketcan: set with `ip link set can0 type can bitrate 1000000`)
    dbc_file: ""                 # empty: the DBC shipped in atlantis_can_bridge/data/atlantis.dbc
    command_timeout_s: 0.5       # s, without a valid rudder command for this long: send hold
    command_max_age_s: 1.0       # s, a command answering an older measurement is refused
    diagnostics_period_s: 1.0    # s
    reconnect_initial_s: 0.1     # s, first delay before reopening a lost bus (doubles per failure)
    reconnect_max_s: 5.0         # s
    receive_timeout_s: 0.05      # s, one bounded wait for a frame
    receive_buffer_bytes: 4194304  # kernel receive buffer of the bus socket: bursts wait there, not dropped
    stamp_source: auto           # receive_time, bus_time (BusTime frames) or auto: bus_time on sim time
    gps_position_std_m: 0.36     # m, reported in NavSatFix covariance
