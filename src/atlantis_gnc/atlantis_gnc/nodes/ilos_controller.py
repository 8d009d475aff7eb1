"""ilos_controller: the peer baseline of the comparisons, ILOS guidance with a speed-scheduled heading loop.

Subscribes  track_error (atlantis_msgs/TrackError)
Publishes   rudder/command (atlantis_msgs/RudderCommand), stamped
            with the track error's stamp (the fix it answers)
Namespace   the names above are relative: in the boat's namespace, /atlantis by
            default (`-r __ns:=/boat1` moves them; atlantis_ros.names)

Not the product: the comparison controller (Børhaug, Pavlov and
Pettersen's ILOS; atlantis_gnc.core.control.ilos), run in the lockstep graph in place
of lqg_controller, on the same track errors, scenarios and seeds. Every new
track error gets one command, a repeated one the same command again; done,
invalid or non-finite inputs get the safe command (MODE_SAFE: the bridge
centres the rudder). Failsafes beyond that are the product's
(lqg_controller's), not this baseline's.
"""

from __future__ import annotations

import math
from typing import Any

from rclpy.node import Node

from atlantis_gnc.core.control import IlosDecision, IlosInput, IlosLoop, ilos_parameters_from_settings
from atlantis_msgs.msg import RudderCommand, TrackError
from atlantis_ros.names import in_boat_namespace
from atlantis_ros.params import ParameterSpec, declare_parameters
from atlantis_ros.qos import COMMAND_QOS, GNC_OUTPUT_QOS
from atlantis_ros.spin import run_node
from atlantis_ros.stamps import ns_to_stamp, stamp_to_ns

__all__ = ["IlosControllerNode", "main", "PARAMETERS"]

_LIVE = " (live)"

NODE_NAME = "ilos_controller"  # renamed by -r __node:=, it still takes its parameter file sections

PARAMETERS = (
    ParameterSpec("lookahead_s", 2.5, "ILOS lookahead time: Delta = lookahead_s V, s (0: the fixed lookahead_m)" + _LIVE, 0.0, 30.0),
    ParameterSpec("lookahead_m", 8.0, "ILOS fixed lookahead Delta when lookahead_s is 0, m" + _LIVE, 0.5, 200.0),
    ParameterSpec("integral_gain", 0.2, "ILOS integral gain sigma (dimensionless)" + _LIVE, 0.0, 10.0),
    ParameterSpec("heading_bandwidth_rad_s", 1.5, "heading loop bandwidth omega, rad/s" + _LIVE, 0.01, 10.0),
    ParameterSpec("heading_damping_s", 0.5, "heading loop derivative gain k_d, s" + _LIVE, 0.0, 10.0),
    ParameterSpec("derivative_filter_s", 0.5, "time constant of the heading error's derivative filter, s" + _LIVE, 0.01, 10.0),
    ParameterSpec("rudder_tracking_s", 0.4, "time constant of the rudder-rate command tracking the angle target, s" + _LIVE, 0.01, 10.0),
    ParameterSpec("rudder_angle_max_deg", 20.0, "rudder angle target limit, deg" + _LIVE, 1.0, 30.0),
    ParameterSpec("rudder_rate_limit_deg_s", 25.0, "rudder-rate command limit (the actuator's), deg/s" + _LIVE, 1.0, 25.0),
    ParameterSpec("speed_floor_mps", 1.0, "floor of the speed the heading gains are scheduled on, m/s" + _LIVE, 0.1, 10.0),
    ParameterSpec("lever_m", 3.62, "L of the yaw rate (V / L) delta, m" + _LIVE, 0.5, 20.0),
    ParameterSpec("cross_track_limit_m", 5.0, "cross-track error beyond this is clipped to it, m" + _LIVE, 0.5, 100.0),
    ParameterSpec("turn_rudder_angle_deg", 15.0, "rudder angle held during the open-loop turns between lines, deg" + _LIVE, 0.0, 30.0),
)

_MODES = {"control": RudderCommand.MODE_CONTROL, "turn": RudderCommand.MODE_OPEN_LOOP, "safe": RudderCommand.MODE_SAFE}


class IlosControllerNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        p = declare_parameters(self, PARAMETERS, check=self.check_parameters, apply=self.apply_parameters,
                               default_name=NODE_NAME)
        self.p = p
        params = ilos_parameters_from_settings(p)
        self.loop = IlosLoop(params, turn_rudder_angle_rad=math.radians(p["turn_rudder_angle_deg"]),
                             cross_track_limit_m=p["cross_track_limit_m"])
        self.last_command: RudderCommand | None = None
        self.command_pub = self.create_publisher(RudderCommand, "rudder/command", GNC_OUTPUT_QOS)
        self.create_subscription(TrackError, "track_error", self.on_track_error, COMMAND_QOS)
        self.get_logger().info(f"ILOS baseline: {params}")

    def check_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters, checked as at start (ValueError: refused); nothing changes here."""
        ilos_parameters_from_settings(p)

    def apply_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters that passed :meth:`check_parameters`, in force from the next track error.

        The integral and the derivative filter keep their state."""
        self.loop.controller.params = ilos_parameters_from_settings(p)
        self.loop.turn_rudder_angle_rad = math.radians(p["turn_rudder_angle_deg"])
        self.loop.cross_track_limit_m = p["cross_track_limit_m"]
        self.get_logger().info("parameters set: " + ", ".join(f"{name} = {p[name]!r}" for name in sorted(changed)))

    def on_track_error(self, msg: TrackError) -> None:
        decision = self.loop.step(IlosInput(
            stamp_ns=stamp_to_ns(msg.header.stamp), valid=bool(msg.valid), phase=int(msg.phase), line_id=int(msg.line_id),
            cross_track_m=msg.cross_track_m, azimuth_error_rad=msg.azimuth_error_rad,
            rudder_angle_rad=msg.rudder_angle_rad, speed_mps=msg.speed_mps, turn_direction=msg.turn_direction))
        if decision is None:
            if self.last_command is not None and msg.header.stamp == self.last_command.header.stamp:
                self.command_pub.publish(self.last_command)  # the same track error again: the same answer
            return
        self.publish(decision)

    def publish(self, d: IlosDecision) -> None:
        cmd = RudderCommand()
        cmd.header.stamp = ns_to_stamp(d.stamp_ns)
        cmd.mode, cmd.rudder_rate_rad_s, cmd.saturated = _MODES[d.kind], float(d.rudder_rate_rad_s), bool(d.saturated)
        self.command_pub.publish(cmd)
        self.last_command = cmd

    def on_shutdown(self) -> None:
        self.publish(IlosDecision(self.get_clock().now().nanoseconds, 0.0, "safe", "controller shutting down"))


def main(args: list[str] | None = None) -> int:
    return run_node(IlosControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
