"""line_guidance: one GNC step per paced GPS fix: the track error to the active line.

Subscribes  /atlantis/gps/fix (sensor_msgs/NavSatFix: paces the step),
            /atlantis/gps/velocity (geometry_msgs/TwistStamped, ENU),
            /atlantis/rudder/angle, /atlantis/heading (the course when the boat
            is too slow)
Publishes   /atlantis/track_error (atlantis_msgs/TrackError), stamped with the
            fix's time, one per paced fix (valid or not, with the reason);
            the same fix again gets the same message again
Service     /atlantis/set_mission (atlantis_msgs/SetMission)

The step runs when a fix that paces it arrives (atlantis_gnc.core.pacing:
with the 10 Hz GPS and `gnc_period_s` 0.2 s, every other fix), from the
velocity, rudder-angle and heading samples that belong to that fix, matched
by stamp (atlantis_gnc.core.sample_sync), each with its own age limit; the
fix status is the fix's own. If a sample has not come `sample_wait_timeout_s`
(wall) after the fix, the step goes with what there is (counted). The
numerical work is atlantis_gnc.core; this node only converts.
"""

from __future__ import annotations

import math
from typing import Any

from geometry_msgs.msg import TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus

from atlantis_gnc.core.errors import GeometryError
from atlantis_gnc.core.guidance import GeoLine, Mission, Phase, course_over_ground, invalid_track_error, track_error
from atlantis_gnc.core.guidance import TrackError as TrackErrorRecord
from atlantis_gnc.core.normalization import Normalization, SpeedNormalization
from atlantis_gnc.core.pacing import FixPacer
from atlantis_gnc.core.sample_sync import FixSynchronizer, SensorBuffer, StepInputs
from atlantis_gnc.ros import (
    LOSSLESS_QOS,
    SENSOR_STREAM_QOS,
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
    ParameterSpec("gnc_period_s", 0.2, "GNC period, s (the paper: 5 Hz); a GPS fix at least this (less pace_tolerance_s) "
                  "after the last pacing fix paces a step: with a 10 Hz GPS every other fix", 0.01, 2.0, read_only=True),
    ParameterSpec("pace_tolerance_s", 0.05, "tolerance of the pacing rule, s (half the GPS period)", 0.0, 1.0, read_only=True),
    ParameterSpec("sample_tolerance_s", 0.005, "a sample stamped within this after the fix counts as taken with it, s", 0.0, 0.1, read_only=True),
    ParameterSpec("velocity_max_age_s", 0.15, "a GPS velocity older than this at the fix makes the step invalid, s", 0.01, 10.0, read_only=True),
    ParameterSpec("rudder_max_age_s", 0.05, "a rudder angle older than this at the fix makes the step invalid, s", 0.01, 10.0, read_only=True),
    ParameterSpec("heading_max_age_s", 0.05, "a heading older than this at the fix makes the step invalid, s", 0.01, 10.0, read_only=True),
    ParameterSpec("frozen_after_s", 2.0, "a rudder angle or heading unchanged for this long is frozen (invalid), s; 0: no check", 0.0, 60.0, read_only=True),
    ParameterSpec("sample_wait_timeout_s", 0.05, "longest wait for a fix's samples before the step goes with what it has, s "
                  "(wall; in lockstep simulation long, params/sim.yaml, so a busy machine cannot change a step)", 0.001, 60.0, read_only=True),
    ParameterSpec("speed_floor_mps", 1.0, "lower bound of the normalizing speed, m/s (eq. 26-27)", 0.1, 10.0),
    ParameterSpec("normalization", "exact", "speed normalization: exact (Y/V^2, psi/V), paper (Y/V, psi/V) or none"),
    ParameterSpec("min_course_speed_mps", 0.3, "below this speed the heading replaces the GPS course, m/s", 0.0, 5.0),
    ParameterSpec("turn_capture_deg", 20.0, "a turn ends when the azimuth error to the next line is within this, deg", 1.0, 90.0),
    ParameterSpec("lines", [0.0], "mission at start: lat_a, lon_a, lat_b, lon_b (deg) per line; [0.0] for none"),
    ParameterSpec("loop", False, "start the mission again after its last line"),
)

_VELOCITY, _RUDDER, _HEADING = "GPS velocity", "rudder angle", "heading"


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
        self.min_course_speed_mps = p["min_course_speed_mps"]
        self.turn_capture_rad = math.radians(p["turn_capture_deg"])
        self.mission: Mission | None = None
        flat = [float(v) for v in p["lines"]]
        if flat != [0.0]:
            self.mission = Mission(lines_from_flat(flat), loop=p["loop"], turn_capture_rad=self.turn_capture_rad)
        self.sync = FixSynchronizer(
            FixPacer(p["gnc_period_s"], p["pace_tolerance_s"]),
            [SensorBuffer(_VELOCITY, p["velocity_max_age_s"]),
             SensorBuffer(_RUDDER, p["rudder_max_age_s"], p["frozen_after_s"]),
             SensorBuffer(_HEADING, p["heading_max_age_s"], p["frozen_after_s"])],
            tolerance_s=p["sample_tolerance_s"],
        )
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.pending_since_ns: int | None = None
        self.sample_wait_timeout_ns = round(p["sample_wait_timeout_s"] * 1e9)
        self.last_published: TrackError | None = None
        self.repeats = 0

        self.create_subscription(NavSatFix, "/atlantis/gps/fix", self.on_fix, SENSOR_STREAM_QOS)
        self.create_subscription(TwistStamped, "/atlantis/gps/velocity", self.on_velocity, SENSOR_STREAM_QOS)
        self.create_subscription(RudderAngle, "/atlantis/rudder/angle", self.on_rudder, SENSOR_STREAM_QOS)
        self.create_subscription(Heading, "/atlantis/heading", self.on_heading, SENSOR_STREAM_QOS)
        self.publisher = self.create_publisher(TrackError, "/atlantis/track_error", LOSSLESS_QOS)
        self.create_service(SetMission, "/atlantis/set_mission", self.on_set_mission)
        self.create_timer(min(0.01, p["sample_wait_timeout_s"]), self.on_wait_timer, clock=self.wall)

    # --- samples in, steps out ---------------------------------------------

    def on_fix(self, msg: NavSatFix) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self.last_published is not None and stamp_ns == stamp_to_ns(self.last_published.header.stamp):
            self.repeats += 1  # the fix again (a lockstep simulator resending a step): the same answer, no new step
            self.publisher.publish(self.last_published)
            return
        ok = msg.status.status >= NavSatStatus.STATUS_FIX
        for inputs in self.sync.fix(stamp_ns, msg.latitude, msg.longitude, ok):
            self.step(inputs)
        if self.sync.pending is None:
            self.pending_since_ns = None
        elif self.sync.pending[0] == stamp_ns:  # this fix now waits for its samples (a repeat keeps its wait)
            self.pending_since_ns = self.wall.now().nanoseconds

    def on_velocity(self, msg: TwistStamped) -> None:
        self.on_sample(_VELOCITY, msg.header.stamp, (msg.twist.linear.x, msg.twist.linear.y))

    def on_rudder(self, msg: RudderAngle) -> None:
        self.on_sample(_RUDDER, msg.header.stamp, (msg.angle_rad,))

    def on_heading(self, msg: Heading) -> None:
        self.on_sample(_HEADING, msg.header.stamp, (msg.yaw_rad,))

    def on_sample(self, name: str, stamp: Any, value: tuple[float, ...]) -> None:
        inputs = self.sync.sample(name, stamp_to_ns(stamp), value)
        if inputs is not None:
            self.pending_since_ns = None
            self.step(inputs)

    def on_wait_timer(self) -> None:
        if self.sync.pending is None or self.pending_since_ns is None:
            return
        if self.wall.now().nanoseconds - self.pending_since_ns >= self.sample_wait_timeout_ns:
            self.pending_since_ns = None
            inputs = self.sync.complete(forced=True)
            self.get_logger().warning(f"GNC step at {inputs.stamp_ns / 1e9:.2f} s went without all its samples "
                                      f"({self.sync.forced} so far)", throttle_duration_sec=5.0)
            self.step(inputs)

    def step(self, inputs: StepInputs) -> None:
        record, reason = self.compute(inputs)
        self.last_published = self.to_msg(record, inputs.stamp_ns, reason)
        self.publisher.publish(self.last_published)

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

    def compute(self, inputs: StepInputs) -> tuple[TrackErrorRecord, str]:
        """The track error of one step and, when invalid, why."""
        if self.mission is None:
            return invalid_track_error(0, Phase.DONE), "no mission"
        if not inputs.valid:
            step = self.mission.step()
            return invalid_track_error(step.line.line_id if step.line else 0, step.phase), "; ".join(inputs.problems)
        velocity, rudder, heading = (inputs.values[n] for n in (_VELOCITY, _RUDDER, _HEADING))
        if velocity is None or rudder is None or heading is None:  # listed in inputs.problems already
            raise RuntimeError("a valid step without all its samples")
        lat, lon = inputs.latitude_deg, inputs.longitude_deg
        ve, vn = velocity
        course = course_over_ground(ve, vn, heading_rad=heading[0], min_course_speed_mps=self.min_course_speed_mps)
        step = self.mission.update(latitude_deg=lat, longitude_deg=lon, course_rad=math.nan if course is None else course)
        if step.line is None:
            return invalid_track_error(0, Phase.DONE), "mission done"
        record = track_error(
            step.line, latitude_deg=lat, longitude_deg=lon, velocity_east_mps=ve, velocity_north_mps=vn,
            rudder_angle_rad=rudder[0], normalization=self.normalization, heading_rad=heading[0],
            min_course_speed_mps=self.min_course_speed_mps, phase=step.phase, turn_direction=step.turn_direction,
        )
        return record, "" if record.valid else "no course (too slow and no heading) or non-finite values"

    def to_msg(self, r: TrackErrorRecord, stamp_ns: int, reason: str) -> TrackError:
        msg = TrackError()
        msg.header.stamp = ns_to_stamp(stamp_ns)  # the fix's time
        msg.header.frame_id = f"line_{r.line_id}"
        msg.line_id, msg.valid, msg.phase, msg.turn_direction = r.line_id, r.valid, int(r.phase), r.turn_direction
        msg.invalid_reason = reason if not r.valid else ""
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
