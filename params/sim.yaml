# Overlay for a simulated boat: give it after each node's own file, e.g.
#   ros2 run atlantis_sim plant_sim --ros-args --params-file params/plant_sim.yaml --params-file params/sim.yaml
#   ros2 run atlantis_can_bridge can_bridge --ros-args --params-file params/can_bridge.yaml --params-file params/sim.yaml
#   ros2 run atlantis_gnc line_guidance --ros-args --params-file params/line_guidance.yaml --params-file params/sim.yaml
#   ros2 run atlantis_gnc lqg_controller --ros-args --params-file params/lqg_controller.yaml --params-file params/sim.yaml
# Every node but the simulator runs on its /clock; the bridge then stamps frames with the bus time (the
# simulator's BusTime frames). The CAN bus between plant_sim and can_bridge is python-can's udp_multicast:
# only inside a private network namespace (scripts/atlantis.py netns), or use socketcan on a vcan0.
/**/can_bridge:
  ros__parameters:
    use_sim_time: true
    interface: udp_multicast
    channel: 239.74.163.2
/**/plant_sim:
  ros__parameters:
    use_sim_time: false          # the simulator is the clock
    interface: udp_multicast
    channel: 239.74.163.2
/**/line_guidance:
  ros__parameters:
    use_sim_time: true
    sample_wait_timeout_s: 5.0   # s (wall): in lockstep every sample comes; only a quiet sensor waits this long
/**/lqg_controller:
  ros__parameters:
    use_sim_time: true
/**/ilos_controller:
  ros__parameters:
    use_sim_time: true
/**/identification_pilot:
  ros__parameters:
    use_sim_time: true
/**/recorder:
  ros__parameters:
    use_sim_time: true
