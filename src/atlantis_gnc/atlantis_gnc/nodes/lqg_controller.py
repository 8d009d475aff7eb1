"""lqg_controller: track error in, rudder-rate command out, one step per track error (5 Hz).

Subscribes  /atlantis/track_error (atlantis_msgs/TrackError)
Publishes   /atlantis/rudder/command (atlantis_msgs/RudderCommand), stamped
            with the track error's stamp (the fix it answers)
            /atlantis/controller/state (atlantis_msgs/ControllerState)

Every track error gets exactly one command; a duplicate or out-of-order
stamp is refused and counted (the estimator does not step again), and the
track error just answered, received again, gets the same command again. The per-step logic (hold
reasons, gaps predicted with the command in force, resets, turns) is
atlantis_gnc.core.control_loop.ControlLoop; this node only converts. Without
any track error for `stale_after_s` it sends the hold command; a controller
file that fails its checks stops the node at start; on shutdown it sends the
hold command.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rclpy.node import Node

from atlantis_gnc.core.control_loop import CommandKind, ControlDecision, ControlInput, ControlLoop, LoopStatus
from atlantis_gnc.core.errors import ModelFileError
from atlantis_gnc.core.guidance import Phase
from atlantis_gnc.core.lqg import load_controller
from atlantis_gnc.ros import (
    COMMAND_QOS,
    LOSSLESS_QOS,
    ParameterSpec,
    declare_parameters,
    ns_to_stamp,
    run_node,
    stamp_to_ns,
)
from atlantis_msgs.msg import ControllerState, RudderCommand, TrackError

__all__ = ["LqgControllerNode", "main", "PARAMETERS"]

PARAMETERS = (
    ParameterSpec("controller_file", "", "controller file written by `design` (YAML)", read_only=True),
    ParameterSpec("stale_after_s", 0.5, "a track error older than this (or none for this long) gives the hold command, s", 0.05, 10.0, read_only=True),
    ParameterSpec("cross_track_limit_m", 5.0, "cross-track error beyond this is clipped to it before the controller, m", 0.5, 100.0, read_only=True),
    ParameterSpec("turn_rudder_angle_deg", 15.0, "rudder angle held during the open-loop turns between lines, deg", 0.0, 30.0, read_only=True),
    ParameterSpec("max_gap_periods", 3, "GNC periods without a measurement the estimator predicts through before it resets", 0, 50, read_only=True),
    ParameterSpec("actuator_timeout_s", 0.5, "the actuator keeps the last command this long (the DBC's contract), s", 0.05, 10.0, read_only=True),
)


def control_input(msg: TrackError) -> ControlInput:
    """The message as the core reads it; an unknown phase is an invalid track error (the hold)."""
    known = msg.phase in {int(p) for p in Phase}
    return ControlInput(
        stamp_ns=stamp_to_ns(msg.header.stamp), valid=msg.valid and known, phase=Phase(msg.phase) if known else Phase.TRACKING,
        line_id=int(msg.line_id),
        normalization=int(msg.normalization), cross_track_m=msg.cross_track_m, azimuth_error_rad=msg.azimuth_error_rad,
        rudder_angle_rad=msg.rudder_angle_rad, cross_track_normalized=msg.cross_track_normalized,
        azimuth_error_normalized=msg.azimuth_error_normalized, turn_direction=msg.turn_direction,
        invalid_reason=msg.invalid_reason if known else f"unknown phase {msg.phase}",
    )


class LqgControllerNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__("lqg_controller", **node_options)
        p = declare_parameters(self, PARAMETERS)
        if not p["controller_file"]:
            raise ValueError("parameter controller_file is required (a file written by `design`)")
        try:
            self.design = load_controller(p["controller_file"])
        except ModelFileError as exc:
            raise ValueError(f"controller file rejected: {exc}") from exc
        self.loop = ControlLoop(
            self.design, cross_track_limit_m=p["cross_track_limit_m"],
            turn_rudder_angle_rad=math.radians(p["turn_rudder_angle_deg"]), stale_after_s=p["stale_after_s"],
            max_gap_periods=p["max_gap_periods"], actuator_timeout_s=p["actuator_timeout_s"],
        )
        self.stale_after_ns = round(p["stale_after_s"] * 1e9)
        self.last_input_ns = self.get_clock().now().nanoseconds
        self.last_command: RudderCommand | None = None
        self.command_pub = self.create_publisher(RudderCommand, "/atlantis/rudder/command", LOSSLESS_QOS)
        self.state_pub = self.create_publisher(ControllerState, "/atlantis/controller/state", LOSSLESS_QOS)
        self.create_subscription(TrackError, "/atlantis/track_error", self.on_track_error, COMMAND_QOS)
        self.create_timer(self.design.model.dt_s, self.on_watchdog)
        self.get_logger().info(
            f"{self.design.kind.name} controller, order {self.design.model.n_states}, "
            f"K = {np.round(self.design.k, 4).tolist()}, limit {self.design.rudder_rate_limit_rad_s:.3f} rad/s"
        )

    def on_track_error(self, msg: TrackError) -> None:
        now_ns = self.get_clock().now().nanoseconds
        decision = self.loop.step(control_input(msg), now_ns)
        if decision is None:
            if self.last_command is not None and msg.header.stamp == self.last_command.header.stamp:
                self.command_pub.publish(self.last_command)  # the same track error again: the same answer
                return
            c = self.loop.counters
            self.get_logger().warning(f"track error stamped {stamp_to_ns(msg.header.stamp) / 1e9:.3f} s refused "
                                      f"(duplicates {c.duplicates}, out of order {c.out_of_order})",
                                      throttle_duration_sec=5.0)
            return
        self.last_input_ns = now_ns
        self.publish(decision, line_id=int(msg.line_id))

    def on_watchdog(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns - self.last_input_ns > self.stale_after_ns:
            self.loop.sent_hold()
            self.publish(ControlDecision(now_ns, 0.0, CommandKind.HOLD, LoopStatus.HOLD,
                                         f"no track error for {(now_ns - self.last_input_ns) / 1e9:.2f} s"),
                         line_id=max(self.loop.line_id, 0))

    def publish(self, d: ControlDecision, *, line_id: int) -> None:
        stamp = ns_to_stamp(d.stamp_ns)
        cmd = RudderCommand()
        cmd.header.stamp = stamp
        cmd.mode, cmd.rudder_rate_rad_s, cmd.saturated = int(d.kind), float(d.rudder_rate_rad_s), bool(d.saturated)
        self.command_pub.publish(cmd)
        self.last_command = cmd
        state = ControllerState()
        state.header.stamp = stamp
        state.kind, state.status, state.status_message = int(self.design.kind), int(d.status), d.message
        state.line_id = line_id
        if d.y is not None and d.x_hat is not None and d.innovation is not None:
            state.measurement, state.state_estimate, state.innovation = d.y.tolist(), d.x_hat.tolist(), d.innovation.tolist()
        state.rudder_rate_command_rad_s, state.saturated = float(d.rudder_rate_rad_s), bool(d.saturated)
        self.state_pub.publish(state)

    def on_shutdown(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        self.publish(ControlDecision(now_ns, 0.0, CommandKind.HOLD, LoopStatus.HOLD, "controller shutting down"),
                     line_id=max(self.loop.line_id, 0))


def main(args: list[str] | None = None) -> int:
    return run_node(LqgControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
