"""line_guidance: GPS fix, velocity and rudder angle in; track error to the active line out, at 5 Hz.

Subscribes  /atlantis/gps/fix (sensor_msgs/NavSatFix), /atlantis/gps/velocity
            (geometry_msgs/TwistStamped, ENU), /atlantis/rudder/angle,
            /atlantis/heading (used for the course when the boat is too slow)
Publishes   /atlantis/track_error (atlantis_msgs/TrackError)
Service     /atlantis/set_mission (atlantis_msgs/SetMission)

The numerical work is atlantis_gnc.core.guidance; this node only converts.
"""

from __future__ import annotations

import math
from typing import Any

from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus

from atlantis_gnc.core.errors import GeometryError
from atlantis_gnc.core.guidance import GeoLine, Mission, Phase, course_over_ground, invalid_track_error, track_error
from atlantis_gnc.core.guidance import TrackError as TrackErrorRecord
from atlantis_gnc.core.normalization import Normalization, SpeedNormalization
from atlantis_gnc.ros import (
    COMMAND_QOS,
    SENSOR_QOS,
    ParameterSpec,
    declare_parameters,
    ns_to_stamp,
    run_node,
    stamp_to_ns,
)
from atlantis_msgs.msg import Heading, RudderAngle, TrackError
from atlantis_msgs.srv import SetMission

__all__ = ["LineGuidanceNode", "main", "PARAMETERS"]

PARAMETERS = (
    ParameterSpec("gnc_period_s", 0.2, "GNC period, s (the paper: 5 Hz)", 0.01, 2.0, read_only=True),
    ParameterSpec("stale_after_s", 0.5, "a fix or velocity older than this is stale, s", 0.05, 10.0),
    ParameterSpec("speed_floor_mps", 1.0, "lower bound of the normalizing speed, m/s (eq. 26-27)", 0.1, 10.0),
    ParameterSpec("normalization", "exact", "speed normalization: exact (Y/V^2, psi/V), paper (Y/V, psi/V) or none"),
    ParameterSpec("min_course_speed_mps", 0.3, "below this speed the heading replaces the GPS course, m/s", 0.0, 5.0),
    ParameterSpec("turn_capture_deg", 20.0, "a turn ends when the azimuth error to the next line is within this, deg", 1.0, 90.0),
    ParameterSpec("lines", [0.0], "mission at start: lat_a, lon_a, lat_b, lon_b (deg) per line; [0.0] for none"),
    ParameterSpec("loop", False, "start the mission again after its last line"),
)


def lines_from_flat(values: list[float]) -> list[GeoLine]:
    """[lat_a, lon_a, lat_b, lon_b, ...] -> lines with ids 1, 2, ..."""
    if len(values) % 4:
        raise ValueError(f"lines needs 4 numbers per line (lat_a, lon_a, lat_b, lon_b); found {len(values)}")
    return [GeoLine(i + 1, *values[4 * i:4 * i + 4]) for i in range(len(values) // 4)]


class LineGuidanceNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__("line_guidance", **node_options)
        p = declare_parameters(self, PARAMETERS)
        try:
            kind = Normalization[str(p["normalization"]).upper()]
        except KeyError as exc:
            raise ValueError(f"parameter normalization must be exact, paper or none; found {p['normalization']!r}") from exc
        self.normalization = SpeedNormalization(kind, p["speed_floor_mps"])
        self.stale_after_ns = int(p["stale_after_s"] * 1e9)
        self.min_course_speed_mps = p["min_course_speed_mps"]
        self.turn_capture_rad = math.radians(p["turn_capture_deg"])
        self.mission: Mission | None = None
        flat = [float(v) for v in p["lines"]]
        if flat != [0.0]:
            self.mission = Mission(lines_from_flat(flat), loop=p["loop"], turn_capture_rad=self.turn_capture_rad)
        self.fix: NavSatFix | None = None
        self.velocity: TwistStamped | None = None
        self.rudder_angle_rad = float("nan")
        self.heading_rad: float | None = None

        self.create_subscription(NavSatFix, "/atlantis/gps/fix", self.on_fix, SENSOR_QOS)
        self.create_subscription(TwistStamped, "/atlantis/gps/velocity", self.on_velocity, SENSOR_QOS)
        self.create_subscription(RudderAngle, "/atlantis/rudder/angle", self.on_rudder, SENSOR_QOS)
        self.create_subscription(Heading, "/atlantis/heading", self.on_heading, SENSOR_QOS)
        self.publisher = self.create_publisher(TrackError, "/atlantis/track_error", COMMAND_QOS)
        self.create_service(SetMission, "/atlantis/set_mission", self.on_set_mission)
        self.create_timer(p["gnc_period_s"], self.on_tick)

    def on_fix(self, msg: NavSatFix) -> None:
        self.fix = msg

    def on_velocity(self, msg: TwistStamped) -> None:
        self.velocity = msg

    def on_rudder(self, msg: RudderAngle) -> None:
        self.rudder_angle_rad = msg.angle_rad

    def on_heading(self, msg: Heading) -> None:
        self.heading_rad = msg.yaw_rad

    def on_set_mission(self, request: SetMission.Request, response: SetMission.Response) -> SetMission.Response:
        try:
            lines = [
                GeoLine(int(l.id), l.start_latitude_deg, l.start_longitude_deg, l.end_latitude_deg, l.end_longitude_deg)
                for l in request.lines
            ]
            self.mission = Mission(lines, loop=request.loop, turn_capture_rad=self.turn_capture_rad)
        except GeometryError as exc:
            response.accepted, response.message = False, str(exc)
            self.get_logger().warning(f"mission refused: {exc}")
            return response
        response.accepted = True
        response.message = f"{len(lines)} lines, first id {lines[0].line_id}"
        self.get_logger().info(f"mission accepted: {response.message}")
        return response

    def fresh(self, now_ns: int) -> bool:
        if self.fix is None or self.velocity is None:
            return False
        if self.fix.status.status < NavSatStatus.STATUS_FIX:
            return False
        oldest = min(stamp_to_ns(self.fix.header.stamp), stamp_to_ns(self.velocity.header.stamp))
        return now_ns - oldest <= self.stale_after_ns

    def on_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        record = self.compute(now_ns)
        self.publisher.publish(self.to_msg(record, now_ns))

    def compute(self, now_ns: int) -> TrackErrorRecord:
        if self.mission is None:
            return invalid_track_error(0, Phase.DONE)
        if not self.fresh(now_ns) or self.fix is None or self.velocity is None:
            step = self.mission.step()
            return invalid_track_error(step.line.line_id if step.line else 0, step.phase)
        lat, lon = self.fix.latitude, self.fix.longitude
        ve, vn = self.velocity.twist.linear.x, self.velocity.twist.linear.y
        course = course_over_ground(ve, vn, heading_rad=self.heading_rad, min_course_speed_mps=self.min_course_speed_mps)
        step = self.mission.update(latitude_deg=lat, longitude_deg=lon, course_rad=math.nan if course is None else course)
        if step.line is None:
            return invalid_track_error(0, Phase.DONE)
        return track_error(
            step.line, latitude_deg=lat, longitude_deg=lon, velocity_east_mps=ve, velocity_north_mps=vn,
            rudder_angle_rad=self.rudder_angle_rad, normalization=self.normalization, heading_rad=self.heading_rad,
            min_course_speed_mps=self.min_course_speed_mps, phase=step.phase, turn_direction=step.turn_direction,
        )

    def to_msg(self, r: TrackErrorRecord, now_ns: int) -> TrackError:
        msg = TrackError()
        msg.header.stamp = ns_to_stamp(now_ns)  # the GNC step's time: a regular 5 Hz grid
        msg.header.frame_id = f"line_{r.line_id}"
        msg.line_id, msg.valid, msg.phase, msg.turn_direction = r.line_id, r.valid, int(r.phase), r.turn_direction
        msg.cross_track_m, msg.azimuth_error_rad = r.cross_track_m, r.azimuth_error_rad
        msg.along_track_m, msg.line_length_m, msg.speed_mps = r.along_track_m, r.line_length_m, r.speed_mps
        msg.rudder_angle_rad = r.rudder_angle_rad if math.isfinite(r.rudder_angle_rad) else 0.0
        msg.normalization = int(self.normalization.kind)
        msg.normalization_speed_mps = r.normalization_speed_mps
        msg.cross_track_normalized, msg.azimuth_error_normalized = r.cross_track_normalized, r.azimuth_error_normalized
        return msg


def main(args: list[str] | None = None) -> int:
    return run_node(LineGuidanceNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
