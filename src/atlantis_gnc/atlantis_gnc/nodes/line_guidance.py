"""line_guidance: one GNC step per paced GPS fix: the track error to the active line.

Subscribes  gps/fix (sensor_msgs/NavSatFix: paces the step),
            gps/velocity (geometry_msgs/TwistStamped, ENU),
            rudder/angle, heading (the course when the boat
            is too slow; yaw and yaw rate), water_speed (dead reckoning)
Publishes   track_error (atlantis_msgs/TrackError), stamped with the
            fix's time, one per paced fix (valid or not, with the reason);
            the same fix again gets the same message again
            mission (atlantis_msgs/Mission, transient local): the mission in
            force, at start and from the step that takes a new one
Service     set_mission (atlantis_msgs/SetMission)
Namespace   the names above are relative: in the boat's namespace, /atlantis by
            default (`-r __ns:=/boat1` moves them; atlantis_ros.names)

The step runs when a fix paces it (with the 10 Hz GPS and `gnc_period_s`
0.2 s, every other fix), from the velocity, rudder-angle and heading samples
matched to that fix by stamp; if a sample has not come `sample_wait_timeout_s`
(wall) after the fix, the step goes with what there is (a one-shot timer armed
for that deadline). A GPS that goes silent does not stop the loop: after every
step a one-shot timer (the node's clock: sim time in simulation) is armed for
the next expected pacing fix + `fix_timeout_s`, and when it fires the step at
the expected stamp goes without a fix (dead-reckoned). Every decision (pacing,
sample matching, the outlier gate, dead reckoning, the deadlines by stamps,
SetMission's checks and answer) is the core's,
atlantis_gnc.core.navigation.guidance_step.GuidanceStep, whose module
docstring states them; this node converts messages to its calls and its
outputs to messages, owns the timers and logs (a burst of fixes the outlier
gate refuses once, a jump it accepts after `outlier_reaccept_count`
consistent fixes once, each start and end of dead reckoning). SetMission is
served by this node, in a callback group of its own; the mission it accepts
is swapped in at the next GNC step. The parameters:
atlantis_gnc.nodes.line_guidance_parameters.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from geometry_msgs.msg import TwistStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.timer import Timer
from sensor_msgs.msg import NavSatFix, NavSatStatus

from atlantis_gnc.core.navigation import GateDecision, GuidanceOutput, GuidanceSettings, GuidanceStep, Mission
from atlantis_gnc.core.navigation.guidance_step import HEADING, RUDDER, WATER
from atlantis_gnc.nodes.line_guidance_parameters import PARAMETERS
from atlantis_msgs.msg import Heading, Line, RudderAngle, TrackError, WaterSpeed
from atlantis_msgs.msg import Mission as MissionMsg
from atlantis_msgs.srv import SetMission
from atlantis_ros.names import in_boat_namespace
from atlantis_ros.params import declare_parameters
from atlantis_ros.qos import GNC_OUTPUT_QOS, LATCHED_QOS, SENSOR_STREAM_QOS
from atlantis_ros.sensor_cdr import SensorMessageError, StampedFloats
from atlantis_ros.spin import run_node
from atlantis_ros.stamps import ns_to_stamp, stamp_to_ns

__all__ = ["LineGuidanceNode", "main", "PARAMETERS", "to_msg"]

NODE_NAME = "line_guidance"  # renamed by -r __node:=, it still takes its parameter file sections


class LineGuidanceNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        p = declare_parameters(self, PARAMETERS, check=self.check_parameters, apply=self.apply_parameters,
                               default_name=NODE_NAME)
        self.p = p
        self.guidance = GuidanceStep.from_parameters(p)
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.sample_wait_timeout_s = p["sample_wait_timeout_s"]
        self.wait_timer: Timer | None = None
        self.wait_for_ns: int | None = None  # stamp of the pending step the wall-clock wait timer is armed for
        self.deadline_timer: Timer | None = None
        self.deadline_for_ns: int | None = None  # expected stamp the fix deadline timer is armed for
        self.last_published: TrackError | None = None

        self.create_subscription(NavSatFix, "gps/fix", self.on_fix, SENSOR_STREAM_QOS)
        self.create_subscription(TwistStamped, "gps/velocity", self.on_velocity, SENSOR_STREAM_QOS)
        # The three 100 Hz streams as bytes (raw=True), read by ros.sensor_cdr: most of a message's cost is rclpy
        # building it as Python objects; the values are the same to the last bit.
        g = self.guidance
        self.streams: dict[str, tuple[StampedFloats, Callable[..., list[GuidanceOutput]]]] = {
            RUDDER: (StampedFloats(RudderAngle, ("angle_rad",)), g.rudder_angle),
            HEADING: (StampedFloats(Heading, ("yaw_rad", "yaw_rate_rad_s")), g.heading),
            WATER: (StampedFloats(WaterSpeed, ("speed_mps",)), g.water_speed)}
        self.unreadable = 0
        for name, msg_type, topic in ((RUDDER, RudderAngle, "rudder/angle"), (HEADING, Heading, "heading"),
                                      (WATER, WaterSpeed, "water_speed")):
            self.create_subscription(msg_type, topic, partial(self.on_sample, name), SENSOR_STREAM_QOS, raw=True)
        self.publisher = self.create_publisher(TrackError, "track_error", GNC_OUTPUT_QOS)
        self.mission_pub = self.create_publisher(MissionMsg, "mission", LATCHED_QOS)
        if self.guidance.mission is not None:
            self.publish_mission(self.guidance.mission, 0)
        # Its own callback group: a multi-threaded executor answers SetMission beside the steps; on the
        # single-threaded one it runs between them, its checks bounded by the core's line count limit.
        self.create_service(SetMission, "set_mission", self.on_set_mission,
                            callback_group=MutuallyExclusiveCallbackGroup())

    def check_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters, checked as at start (ValueError: refused); nothing changes here."""
        GuidanceSettings.from_parameters(p)

    def apply_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters that passed :meth:`check_parameters`, in force from the next step."""
        self.guidance.configure(GuidanceSettings.from_parameters(p))
        self.sample_wait_timeout_s = p["sample_wait_timeout_s"]
        self.get_logger().info("parameters set: " + ", ".join(f"{name} = {p[name]!r}" for name in sorted(changed)))

    def on_set_mission(self, request: SetMission.Request, response: SetMission.Response) -> SetMission.Response:
        """SetMission: checked and offered to the core, in force from its next step."""
        reply = self.guidance.request_mission(request.lines, loop=request.loop)
        response.accepted, response.message = reply.accepted, reply.message
        if reply.accepted:
            self.get_logger().info(f"mission accepted: {reply.message}")
        else:
            self.get_logger().warning(reply.message)
        return response

    # --- samples in, steps out ---------------------------------------------

    def on_fix(self, msg: NavSatFix) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        known = msg.position_covariance_type != NavSatFix.COVARIANCE_TYPE_UNKNOWN
        outcome = self.guidance.fix(stamp_ns, msg.latitude, msg.longitude, fix_ok=msg.status.status >= NavSatStatus.STATUS_FIX,
                                    position_covariance_m2=list(msg.position_covariance) if known else None)
        if outcome.repeat:
            if self.last_published is not None:
                self.publisher.publish(self.last_published)  # the same answer, no new step
            return
        for output in outcome.caught_up:
            self.publish(output)
        if outcome.gate is not None:
            self.log_gate(outcome.gate, stamp_ns)
        if not outcome.refused:
            self.run_steps(outcome.steps)

    def on_velocity(self, msg: TwistStamped) -> None:
        self.run_ready(self.guidance.velocity(stamp_to_ns(msg.header.stamp), msg.twist.linear.x, msg.twist.linear.y))

    def on_sample(self, name: str, raw: bytes) -> None:
        """A serialized 100 Hz sample to the core; bytes that are no such message are dropped (counted, logged)."""
        reader, feed = self.streams[name]
        try:
            stamp_ns, values = reader.read(raw)
        except SensorMessageError as exc:
            self.unreadable += 1
            self.get_logger().warning(f"{name} sample dropped ({self.unreadable} so far): {exc}", throttle_duration_sec=5.0)
            return
        self.run_ready(feed(stamp_ns, *values))

    def run_ready(self, ready: Sequence[GuidanceOutput]) -> None:
        """The step a sample made ready, if any (none: no timer changes)."""
        if ready:
            self.run_steps(ready)

    def run_steps(self, ready: Sequence[GuidanceOutput]) -> None:
        """Publish the steps that became ready, then arm the timers for what is pending and expected next."""
        for output in ready:
            self.publish(output)
        self.arm_sample_wait()
        self.arm_deadline()

    # --- deadlines (one-shot timers armed for the instant, never polls) -------

    def arm_sample_wait(self) -> None:
        pending = self.guidance.pending_ns()
        if pending == self.wait_for_ns:
            return  # armed for this step already (or nothing pending and nothing armed)
        self.cancel_timer(self.wait_timer)
        self.wait_timer, self.wait_for_ns = None, pending
        if pending is not None:
            self.wait_timer = self.create_timer(self.sample_wait_timeout_s, self.on_sample_wait_expired, clock=self.wall)

    def on_sample_wait_expired(self) -> None:
        self.cancel_timer(self.wait_timer)
        self.wait_timer = None
        armed_for, self.wait_for_ns = self.wait_for_ns, None
        output = self.guidance.sample_wait_expired(armed_for)
        if output is None:
            self.arm_sample_wait()  # that step went meanwhile: wait for the one pending now
            return
        self.get_logger().warning(f"GNC step at {output.stamp_ns / 1e9:.2f} s went without all its samples "
                                  f"({self.guidance.sync.forced} so far)", throttle_duration_sec=5.0)
        self.run_steps([output])

    def arm_deadline(self) -> None:
        expected = self.guidance.expected_ns()
        if expected is None or expected == self.deadline_for_ns:
            return
        self.cancel_timer(self.deadline_timer)
        self.deadline_for_ns = expected
        now_ns = self.get_clock().now().nanoseconds
        delay_s = max(expected + self.guidance.fix_timeout_ns - now_ns, 1_000_000) / 1e9
        self.deadline_timer = self.create_timer(delay_s, self.on_fix_deadline)

    def on_fix_deadline(self) -> None:
        self.cancel_timer(self.deadline_timer)
        self.deadline_timer = None
        expected, self.deadline_for_ns = self.deadline_for_ns, None
        ready = self.guidance.fix_deadline(expected, self.get_clock().now().nanoseconds)
        if ready is None:
            self.arm_deadline()  # a fix paced a step meanwhile, or the clock went back (a restarted simulation)
            return
        self.run_steps(ready)

    def cancel_timer(self, timer: Timer | None) -> None:
        if timer is not None:
            timer.cancel()
            self.destroy_timer(timer)

    # --- one GNC step out --------------------------------------------------

    def publish_mission(self, mission: Mission, stamp_ns: int) -> None:
        """The mission in force, for the viewers (latched: a late joiner gets it)."""
        msg = MissionMsg(loop=mission.loop, lines=[
            Line(id=line.line_id, start_latitude_deg=line.start_latitude_deg, start_longitude_deg=line.start_longitude_deg,
                 end_latitude_deg=line.end_latitude_deg, end_longitude_deg=line.end_longitude_deg)
            for line in mission.lines])
        msg.header.stamp = ns_to_stamp(stamp_ns)
        self.mission_pub.publish(msg)

    def publish(self, output: GuidanceOutput) -> None:
        """One step: its notes logged, the mission it took in force, its track error."""
        log = self.get_logger()
        if output.mission is not None:
            self.publish_mission(output.mission, output.stamp_ns)
        if output.dead_reckoning_ended_s is not None:
            log.info(f"good fix at {output.stamp_ns / 1e9:.2f} s after {output.dead_reckoning_ended_s:.2f} s of dead reckoning")
        if output.dead_reckoning_started:
            log.warning(f"{output.dead_reckoning_started} at {output.stamp_ns / 1e9:.2f} s: dead-reckoning from the "
                        f"good fix {output.fix_lost_s:.2f} s before")
        self.last_published = to_msg(output)
        self.publisher.publish(self.last_published)

    def log_gate(self, decision: GateDecision, stamp_ns: int) -> None:
        log, gate = self.get_logger(), self.guidance.gate
        if decision.reaccepted:
            log.warning(f"fix at {stamp_ns / 1e9:.2f} s accepted as a real jump of {decision.distance_m:.1f} m: "
                        f"{gate.reaccept_count} consecutive fixes consistent with one another "
                        f"({gate.reaccepted} so far)")
        elif decision.burst_start:
            log.warning(f"{decision.reason} at {stamp_ns / 1e9:.2f} s; dead-reckoning ({gate.rejected} rejected so far; "
                        "logged once per burst)")


def to_msg(output: GuidanceOutput) -> TrackError:
    """The step as a message, stamped with the fix's time (the expected one for a step without a fix)."""
    r = output.record
    msg = TrackError()
    msg.header.stamp = ns_to_stamp(output.stamp_ns)
    msg.header.frame_id = f"line_{r.line_id}"
    msg.line_id, msg.valid, msg.phase, msg.turn_direction = r.line_id, r.valid, int(r.phase), r.turn_direction
    msg.invalid_reason = output.reason if not r.valid else ""
    msg.cross_track_m, msg.azimuth_error_rad = r.cross_track_m, r.azimuth_error_rad
    msg.along_track_m, msg.line_length_m, msg.speed_mps = r.along_track_m, r.line_length_m, r.speed_mps
    msg.rudder_angle_rad = r.rudder_angle_rad if math.isfinite(r.rudder_angle_rad) else 0.0
    msg.normalization = int(output.normalization)
    msg.normalization_speed_mps = r.normalization_speed_mps
    msg.cross_track_normalized, msg.azimuth_error_normalized = r.cross_track_normalized, r.azimuth_error_normalized
    msg.position_source = int(output.source)
    msg.fix_lost_s = output.fix_lost_s
    msg.yaw_rate_rad_s = output.yaw_rate_rad_s if math.isfinite(output.yaw_rate_rad_s) else 0.0
    msg.outliers_rejected = output.outliers_rejected
    return msg


def main(args: list[str] | None = None) -> int:
    return run_node(LineGuidanceNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
