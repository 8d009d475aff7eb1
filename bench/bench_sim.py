"""Benchmark: real-time factor of the simulator alone and of the closed loop (issue 5).

1. the plant core alone (100 Hz integration and sensor models, no ROS, no CAN);
2. the plant_sim node alone in its own process (CAN frames on udp_multicast,
   /clock over DDS), asked for 100x;
3. the closed loop: plant_sim, can_bridge, line_guidance, lqg_controller in
   separate processes, asked for 10x and 20x.
The factor is sim seconds over wall seconds once /clock runs (start-up
excluded). Run with `make bench` or `python3 scripts/atlantis.py bench sim`.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def plant_core() -> float:
    from atlantis_sim.core.plant import CatamaranPlant

    plant = CatamaranPlant()
    steps = 20000
    start = time.perf_counter()
    for _ in range(steps):
        plant.step(0.01)
        plant.sensors()
    return steps * plant.params.step_s / (time.perf_counter() - start)


def plant_node_alone(work: Path) -> float:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from atlantis_gnc.graph import NodeSpec, node_graph
    from atlantis_gnc.ros import stamp_to_ns
    from atlantis_sim.closed_loop import UDP_MULTICAST_GROUP

    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    try:
        node = Node("bench", context=context)
        clocks: list[tuple[float, float]] = []
        node.create_subscription(Clock, "/clock", lambda m: clocks.append((time.monotonic(), stamp_to_ns(m.clock) / 1e9)), 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        with node_graph(work / "logs_plant") as graph:
            graph.start(NodeSpec("atlantis_sim", "plant_sim", [ROOT / "params" / "plant_sim.yaml"],
                                 {"speed_factor": 100.0, "interface": "udp_multicast", "channel": UDP_MULTICAST_GROUP}))
            deadline = time.monotonic() + 30
            while (not clocks or clocks[-1][0] - clocks[0][0] < 8.0) and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
        (w0, s0), (w1, s1) = clocks[0], clocks[-1]
        return (s1 - s0) / (w1 - w0)
    finally:
        rclpy.try_shutdown(context=context)


def closed_loop(work: Path, speed_factor: float) -> tuple[float, float]:
    from atlantis_gnc.core.kinematic import discretize, normalized_kinematic_model
    from atlantis_gnc.core.lqg import ControllerKind, design_controller, save_controller
    from atlantis_sim.closed_loop import SimRun, run_sim, straight_line

    controller = save_controller(work / "controller.yaml", design_controller(
        discretize(normalized_kinematic_model()), cross_track_max=0.15, rudder_rate_max_rad_s=math.radians(25),
        kind=ControllerKind.KINEMATIC_LQR))
    duration = 15.0 * speed_factor
    run = run_sim(SimRun(lines=[straight_line((36.8, -121.8), length_m=2 * duration + 100)], duration_s=duration,
                         controller_file=controller, sim={"speed_factor": speed_factor}, wall_timeout_s=120),
                  params_dir=ROOT / "params", log_dir=work / f"logs_{speed_factor:g}")
    return run.steady_real_time_factor, run.score.cross_track_std_m if run.score else math.nan


def main() -> int:
    if os.environ.get("ATLANTIS_NETNS") != "private":
        print("run inside the private network namespace: python3 scripts/atlantis.py bench sim", file=sys.stderr)
        return 2
    work = Path(tempfile.mkdtemp(prefix="bench_sim_"))
    print(f"plant core alone (no ROS, no CAN):           {plant_core():7.1f}x real time", flush=True)
    print(f"plant_sim node alone, asked for 100x:         {plant_node_alone(work):7.1f}x real time", flush=True)
    for factor in (10.0, 20.0):
        rtf, std = closed_loop(work, factor)
        print(f"closed loop (sim, bridge, guidance, controller), asked for {factor:g}x: {rtf:5.1f}x real time "
              f"(STE std {std:.3f} m)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
