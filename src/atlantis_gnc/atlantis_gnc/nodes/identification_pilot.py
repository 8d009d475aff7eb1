"""identification_pilot: drives the identification passes of section 5.1 in place of the controller.

Subscribes  track_error (from line_guidance, at the GNC rate)
Publishes   rudder/command (mode OPEN_LOOP; HOLD when the track
            error is invalid or the mission is done), stamped with the track
            error's stamp, so a bag pairs each command with its sample.
Namespace   the names above are relative: in the boat's namespace, /atlantis by
            default (`-r __ns:=/boat1` moves them; atlantis_ros.names)

The pilot is atlantis_gnc.core.identification.pilot: pseudo-random maximum-rate slews and holds
of several lengths on the passes (PRBS-like), the rudder kept within
`rudder_limit_deg` of centre (off its stops), open-loop turns between them;
deterministic given `seed`.
"""

from __future__ import annotations

import math
from typing import Any

from rclpy.node import Node

from atlantis_gnc.core.identification import IdentificationPilot, PilotParameters
from atlantis_msgs.msg import RudderCommand, TrackError
from atlantis_ros.names import in_boat_namespace
from atlantis_ros.params import ParameterSpec, declare_parameters, with_read_only_reason
from atlantis_ros.qos import COMMAND_QOS, GNC_OUTPUT_QOS
from atlantis_ros.spin import run_node
from atlantis_ros.stamps import stamp_to_ns

__all__ = ["IdentificationPilotNode", "main", "PARAMETERS"]

NODE_NAME = "identification_pilot"  # renamed by -r __node:=, it still takes its parameter file sections

PARAMETERS = with_read_only_reason((
    ParameterSpec("rudder_rate_deg_s", 25.0, "slew rate of the passes (the actuator's maximum), deg/s", 1.0, 60.0, read_only=True),
    ParameterSpec("rudder_limit_deg", 15.0, "the pilot does not slew the rudder beyond this (off the 25 deg stops), deg",
                  1.0, 30.0, read_only=True),
    ParameterSpec("hold_min_s", 0.2, "shortest choice; choices last hold_min_s * 2^k up to hold_max_s, s", 0.1, 10.0,
                  read_only=True),
    ParameterSpec("hold_max_s", 1.6, "longest choice, s", 0.1, 10.0, read_only=True),
    ParameterSpec("cross_track_excursion_m", 5.0, "cross-track scale of the restoring bias, m", 0.5, 50.0, read_only=True),
    ParameterSpec("azimuth_excursion_deg", 35.0, "azimuth scale of the restoring bias, deg", 5.0, 90.0, read_only=True),
    ParameterSpec("turn_rudder_angle_deg", 15.0, "rudder held during the turns between passes, deg", 1.0, 30.0, read_only=True),
    ParameterSpec("gnc_period_s", 0.2, "period of the track error it answers, s", 0.01, 2.0, read_only=True),
    ParameterSpec("seed", 0, "seed of the pilot's choices", 0, 2**31 - 1, read_only=True),
), "the pilot is built at start: the passes are one seeded sequence")


class IdentificationPilotNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        p = declare_parameters(self, PARAMETERS, default_name=NODE_NAME)
        self.pilot = IdentificationPilot(PilotParameters(
            rudder_rate_rad_s=math.radians(p["rudder_rate_deg_s"]), rudder_limit_rad=math.radians(p["rudder_limit_deg"]),
            hold_min_s=p["hold_min_s"], hold_max_s=p["hold_max_s"], cross_track_excursion_m=p["cross_track_excursion_m"],
            azimuth_excursion_rad=math.radians(p["azimuth_excursion_deg"]),
            turn_rudder_angle_rad=math.radians(p["turn_rudder_angle_deg"]), gnc_period_s=p["gnc_period_s"], seed=p["seed"],
        ))
        self.command_pub = self.create_publisher(RudderCommand, "rudder/command", GNC_OUTPUT_QOS)
        self.create_subscription(TrackError, "track_error", self.on_track_error, COMMAND_QOS)

    def on_track_error(self, msg: TrackError) -> None:
        values = (msg.cross_track_m, msg.azimuth_error_rad, msg.rudder_angle_rad)
        mode, rate = RudderCommand.MODE_HOLD, 0.0
        if msg.valid and all(math.isfinite(v) for v in values):
            if msg.phase == TrackError.PHASE_TRACKING:
                mode = RudderCommand.MODE_OPEN_LOOP
                rate = self.pilot.command(stamp_to_ns(msg.header.stamp) / 1e9, *values)
            elif msg.phase == TrackError.PHASE_TURNING:
                mode = RudderCommand.MODE_OPEN_LOOP
                rate = self.pilot.turn_command(int(math.copysign(1, msg.turn_direction)), msg.rudder_angle_rad)
        cmd = RudderCommand(mode=mode, rudder_rate_rad_s=rate)
        cmd.header.stamp = msg.header.stamp
        self.command_pub.publish(cmd)

    def on_shutdown(self) -> None:
        cmd = RudderCommand(mode=RudderCommand.MODE_HOLD, rudder_rate_rad_s=0.0)
        cmd.header.stamp = self.get_clock().now().to_msg()
        self.command_pub.publish(cmd)


def main(args: list[str] | None = None) -> int:
    return run_node(IdentificationPilotNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
