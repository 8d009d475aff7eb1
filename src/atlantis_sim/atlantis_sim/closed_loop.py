"""One closed-loop run in simulation across real node processes, scored.

plant_sim, line_guidance and lqg_controller each run in their own process
(:mod:`atlantis_gnc.graph`); this process watches the run with a RunMonitor
node and stops everything at the end, on failure too.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from atlantis_gnc.core.geodesy import LocalTangentPlane
from atlantis_gnc.core.guidance import GeoLine
from atlantis_gnc.graph import GraphError, NodeSpec, node_graph
from atlantis_sim.core.scoring import CrossTrackScore, score
from atlantis_sim.nodes.run_monitor import RunMonitor, RunSamples

__all__ = ["ClosedLoopRun", "run_closed_loop", "straight_line"]


@dataclass(frozen=True)
class ClosedLoopRun:
    score: CrossTrackScore
    samples: RunSamples
    exit_codes: Mapping[str, int]
    wall_s: float
    sim_s: float


def straight_line(origin_deg: tuple[float, float], *, length_m: float, azimuth_rad: float = 0.0, line_id: int = 1) -> GeoLine:
    """A line from the origin, `length_m` long, at ENU azimuth `azimuth_rad`."""
    plane = LocalTangentPlane(*origin_deg)
    lat, lon, _ = plane.to_geodetic(length_m * math.cos(azimuth_rad), length_m * math.sin(azimuth_rad))
    return GeoLine(line_id, origin_deg[0], origin_deg[1], lat, lon)


def run_closed_loop(
    *,
    params_dir: Path,
    log_dir: Path,
    controller_file: Path,
    lines: list[GeoLine],
    duration_s: float,
    settle_s: float = 30.0,
    sim_overrides: Mapping[str, object] | None = None,
    domain_id: int | None = None,
    wall_timeout_s: float = 300.0,
) -> ClosedLoopRun:
    """Run the graph until `duration_s` of sim time; score after `settle_s` on each line."""
    env = dict(os.environ)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    flat = [v for line in lines for v in (line.start_latitude_deg, line.start_longitude_deg,
                                          line.end_latitude_deg, line.end_longitude_deg)]
    sim = {"origin_latitude_deg": lines[0].start_latitude_deg, "origin_longitude_deg": lines[0].start_longitude_deg,
           **(sim_overrides or {})}
    context = Context()
    rclpy.init(context=context, domain_id=int(env.get("ROS_DOMAIN_ID", "0")))
    started = time.monotonic()
    try:
        monitor = RunMonitor(lines, settle_s=settle_s, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(monitor)
        with node_graph(log_dir, env) as graph:
            graph.start(NodeSpec("atlantis_gnc", "lqg_controller", [params_dir / "lqg_controller.yaml"],
                                 {"controller_file": str(controller_file), "use_sim_time": True}))
            graph.start(NodeSpec("atlantis_gnc", "line_guidance", [params_dir / "line_guidance.yaml"],
                                 {"lines": flat, "use_sim_time": True}))
            graph.start(NodeSpec("atlantis_sim", "plant_sim", [params_dir / "plant_sim.yaml"], sim))
            last_check = 0.0
            while monitor.sim_time_s < duration_s:
                executor.spin_once(timeout_sec=0.05)
                now = time.monotonic()
                if now - last_check > 1.0:
                    graph.check_alive()
                    last_check = now
                if now - started > wall_timeout_s:
                    raise GraphError(
                        f"the run reached only {monitor.sim_time_s:.1f} s of {duration_s} s sim time in "
                        f"{wall_timeout_s} s wall time; node logs in {log_dir}"
                    )
            sim_s = monitor.sim_time_s
        exit_codes = graph.stop()
        wall_s = time.monotonic() - started
        return ClosedLoopRun(score(monitor.samples.cross_track_m, monitor.samples.true_cross_track_m),
                             monitor.samples, exit_codes, wall_s, sim_s)
    finally:
        rclpy.try_shutdown(context=context)
