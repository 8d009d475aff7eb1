"""lqg_controller: track error in, rudder-rate command out, one LQG step per track error (5 Hz).

Subscribes  /atlantis/track_error (atlantis_msgs/TrackError)
Publishes   /atlantis/rudder/command (atlantis_msgs/RudderCommand)
            /atlantis/controller/state (atlantis_msgs/ControllerState)

Safety: an invalid, non-finite or stale track error, or none for
`stale_after_s`, gives the hold command (rate 0) and a HOLD state with the
reason; the estimator is reset when the line changes or a turn ends; a
controller file that fails its checks stops the node at start. On shutdown
the hold command is sent. The numerical work is atlantis_gnc.core.lqg.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rclpy.node import Node

from atlantis_gnc.core.errors import ModelFileError
from atlantis_gnc.core.guidance import Phase
from atlantis_gnc.core.lqg import LqgController, load_controller, measurement
from atlantis_gnc.core.turns import turn_rate_command
from atlantis_gnc.ros import COMMAND_QOS, ParameterSpec, declare_parameters, run_node, stamp_to_ns
from atlantis_msgs.msg import ControllerState, RudderCommand, TrackError

__all__ = ["LqgControllerNode", "main", "PARAMETERS"]

PARAMETERS = (
    ParameterSpec("controller_file", "", "controller file written by `design` (YAML)", read_only=True),
    ParameterSpec("stale_after_s", 0.5, "a track error older than this (or none for this long) gives the hold command, s", 0.05, 10.0),
    ParameterSpec("cross_track_limit_m", 5.0, "cross-track error beyond this is clipped to it before the controller, m", 0.5, 100.0),
    ParameterSpec("turn_rudder_angle_deg", 15.0, "rudder angle held during the open-loop turns between lines, deg", 0.0, 30.0),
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
        self.controller = LqgController(self.design)
        self.limit = self.design.rudder_rate_limit_rad_s
        self.dt_s = self.design.model.dt_s
        self.stale_after_ns = int(p["stale_after_s"] * 1e9)
        self.cross_track_limit_m = p["cross_track_limit_m"]
        self.turn_rudder_angle_rad = math.radians(p["turn_rudder_angle_deg"])
        self.expected_normalization = int(self.design.model.normalization)
        self.active_line = -1
        self.last_phase = Phase.DONE
        self.last_input_ns = self.get_clock().now().nanoseconds
        self.command_pub = self.create_publisher(RudderCommand, "/atlantis/rudder/command", COMMAND_QOS)
        self.state_pub = self.create_publisher(ControllerState, "/atlantis/controller/state", COMMAND_QOS)
        self.create_subscription(TrackError, "/atlantis/track_error", self.on_track_error, COMMAND_QOS)
        self.create_timer(self.dt_s, self.on_watchdog)
        self.get_logger().info(
            f"{self.design.kind.name} controller, order {self.design.model.n_states}, "
            f"K = {np.round(self.design.k, 4).tolist()}, limit {self.limit:.3f} rad/s"
        )

    def measurement(self, msg: TrackError) -> np.ndarray:
        return measurement(msg, normalized=self.expected_normalization != 0, cross_track_limit_m=self.cross_track_limit_m)

    def reason_to_hold(self, msg: TrackError, y: np.ndarray, now_ns: int) -> str | None:
        if not msg.valid:
            return "track error invalid (no fix, stale or non-finite sensors)"
        if not np.all(np.isfinite(y)):
            return "track error has non-finite values"
        if now_ns - stamp_to_ns(msg.header.stamp) > self.stale_after_ns:
            return f"track error stale by {(now_ns - stamp_to_ns(msg.header.stamp)) / 1e9:.2f} s"
        if msg.phase == TrackError.PHASE_TRACKING and msg.normalization != self.expected_normalization:
            return f"track error normalization {msg.normalization}, the controller's model expects {self.expected_normalization}"
        return None

    def on_track_error(self, msg: TrackError) -> None:
        now_ns = self.get_clock().now().nanoseconds
        y = self.measurement(msg)
        if msg.phase == TrackError.PHASE_DONE:
            self.hold(msg, "mission done or none given")
            return
        reason = self.reason_to_hold(msg, y, now_ns)
        if reason:
            self.hold(msg, reason)
            return
        self.last_input_ns = now_ns
        phase = Phase(msg.phase)
        if phase is Phase.TURNING:
            rate = turn_rate_command(
                rudder_angle_rad=msg.rudder_angle_rad, target_rad=msg.turn_direction * self.turn_rudder_angle_rad,
                dt_s=self.dt_s, limit_rad_s=self.limit,
            )
            self.controller.reset()
            self.active_line, self.last_phase = msg.line_id, phase
            self.publish(msg, rate, saturated=abs(rate) >= self.limit, mode=RudderCommand.MODE_OPEN_LOOP,
                         status=ControllerState.STATUS_ACTIVE, message="open-loop turn")
            return
        status, message = ControllerState.STATUS_ACTIVE, ""
        if msg.line_id != self.active_line or self.last_phase is not Phase.TRACKING:
            self.controller.reset()
            status, message = ControllerState.STATUS_RESET, f"estimator reset for line {msg.line_id}"
            self.active_line, self.last_phase = msg.line_id, phase
        result = self.controller.step(y)
        if not math.isfinite(result.rudder_rate_rad_s):
            self.controller.reset()
            self.hold(msg, "controller produced a non-finite command; estimator reset")
            return
        self.publish(msg, result.rudder_rate_rad_s, saturated=result.saturated, mode=RudderCommand.MODE_CONTROL,
                     status=status, message=message, y=y, x_hat=result.x_hat_next, innovation=result.innovation)

    def on_watchdog(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns - self.last_input_ns > self.stale_after_ns:
            self.hold(None, f"no valid track error for {(now_ns - self.last_input_ns) / 1e9:.2f} s")

    def hold(self, msg: TrackError | None, reason: str) -> None:
        self.publish(msg, 0.0, saturated=False, mode=RudderCommand.MODE_HOLD, status=ControllerState.STATUS_HOLD,
                     message=reason)

    def publish(
        self, source: TrackError | None, rate: float, *, saturated: bool, mode: int, status: int, message: str,
        y: np.ndarray | None = None, x_hat: np.ndarray | None = None, innovation: np.ndarray | None = None,
    ) -> None:
        stamp = source.header.stamp if source is not None else self.get_clock().now().to_msg()
        cmd = RudderCommand()
        cmd.header.stamp = stamp
        cmd.mode, cmd.rudder_rate_rad_s, cmd.saturated = mode, float(rate), bool(saturated)
        self.command_pub.publish(cmd)
        state = ControllerState()
        state.header.stamp = stamp
        state.kind, state.status, state.status_message = int(self.design.kind), status, message
        state.line_id = source.line_id if source is not None else max(self.active_line, 0)
        if y is not None and x_hat is not None and innovation is not None:
            state.measurement, state.state_estimate, state.innovation = y.tolist(), x_hat.tolist(), innovation.tolist()
        state.rudder_rate_command_rad_s, state.saturated = float(rate), bool(saturated)
        self.state_pub.publish(state)

    def on_shutdown(self) -> None:
        self.hold(None, "controller shutting down")


def main(args: list[str] | None = None) -> int:
    return run_node(LqgControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
