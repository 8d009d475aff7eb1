"""standard_views: the boat in the standard messages users' tools expect (rviz, Foxglove, robot_localization).

Topics are relative to the node's namespace (``atlantis`` by default; ``-r __ns:=/boat1`` moves them all).

Subscribes  heading (atlantis_msgs/Heading), gps/fix (sensor_msgs/NavSatFix),
            gps/velocity (geometry_msgs/TwistStamped, ENU), track_error
            (atlantis_msgs/TrackError: the active line's id); best effort: a viewer
            never holds the GNC chain back; mission (atlantis_msgs/Mission,
            transient local): guidance's mission
Publishes   imu (sensor_msgs/Imu, frame base_link): orientation from the ENU yaw,
            angular velocity z the yaw rate, covariances from the heading
            sensor's spec, linear acceleration unknown (covariance[0] = -1);
            one per heading sample
            odom (nav_msgs/Odometry, frame map, child base_link): pose from
            the fix (ENU in the map frame) and the heading matched to it by stamp,
            twist from the GPS velocity matched by stamp, rotated into base_link;
            one per good fix
            path (nav_msgs/Path, map, transient local): the active line A -> B
            markers (visualization_msgs/MarkerArray, map): the mission's lines,
            the active one, the boat and its track so far (bounded), every
            `markers_period_s` of fix time
Every message carries the stamp of the source message it came from.

The map frame (REP-105) is the tangent plane at the mission's first line
start, as guidance's frame for that line: the `lines` parameter's (ids 1, 2,
... in order, as guidance numbers them), else the first mission guidance
publishes, else `origin` or the first good fix; once set it stays (a new
mission moves the lines, not the map). The lines are the parameter's until
guidance publishes its mission, then each mission it takes (one sent by
SetMission included). The numbers come from atlantis_gnc.core.views (views:
IMU covariances, odometry; geometry: the map origin, path poses, markers'
shapes, sizes and colours); this node matches samples by stamp and copies the
numbers into messages.
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import Point, PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from atlantis_gnc.core.common import GeometryError
from atlantis_gnc.core.navigation import GeoLine
from atlantis_gnc.core.views import (
    FixMatcher,
    MapFrame,
    MarkerKind,
    MarkerView,
    OdometryView,
    Quaternion,
    TrackHistory,
    ViewNoise,
    fix_covariance,
    imu_view,
    map_frame_at_start,
    marker_views,
    markers_due,
    mission_lines,
    odometry_view,
    path_poses,
)
from atlantis_gnc.nodes.standard_views_parameters import PARAMETERS
from atlantis_msgs.msg import Heading, Mission, TrackError
from atlantis_ros.names import in_boat_namespace
from atlantis_ros.params import declare_parameters
from atlantis_ros.qos import LATCHED_QOS
from atlantis_ros.spin import run_node
from atlantis_ros.stamps import ns_to_stamp, stamp_to_ns

__all__ = ["StandardViewsNode", "main", "PARAMETERS", "VIEW_QOS", "VIEW_INPUT_QOS"]

NODE_NAME = "standard_views"  # renamed by -r __node:=, it still takes its parameter file sections

VIEW_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
"""The views: reliable (rviz's default subscription is reliable; a reliable publisher serves best effort too)."""

VIEW_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
"""What a viewer subscribes with: best effort, so it never holds a reliable GNC publisher back, and 1 s of the
100 Hz sensors deep, so a busy viewer (or a lockstep simulation faster than real time) drops few."""


_MARKER_TYPES = {MarkerKind.LINE_LIST: Marker.LINE_LIST, MarkerKind.LINE_STRIP: Marker.LINE_STRIP,
                 MarkerKind.ARROW: Marker.ARROW}


def _set_orientation(target: Any, q: Quaternion) -> None:
    target.x, target.y, target.z, target.w = q.x, q.y, q.z, q.w


class StandardViewsNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        self.p = declare_parameters(self, PARAMETERS, apply=self.apply_parameters, default_name=NODE_NAME)
        self.lines: dict[int, GeoLine] = {line.line_id: line for line in mission_lines(self.p["lines"])}
        self.frame: MapFrame | None = map_frame_at_start(self.p["origin"], self.lines.values())
        self.noise = ViewNoise.from_parameters(self.p)
        self.map_frame, self.base_frame = str(self.p["map_frame"]), str(self.p["base_frame"])
        self.matcher = FixMatcher(heading_max_age_ns=self._ns(self.p["heading_max_age_s"]),
                                  velocity_max_age_ns=self._ns(self.p["velocity_max_age_s"]))
        self.track = TrackHistory(max_points=self.p["track_max_points"], min_spacing_m=self.p["track_min_spacing_m"])
        self.last_odom: Odometry | None = None
        self.last_view: OdometryView | None = None
        self.last_markers_ns: int | None = None
        self.active_line_id = 0
        self.unknown_line_ids: set[int] = set()
        self.counts = {"imu": 0, "odom": 0, "path": 0, "markers": 0, "fix_without_heading": 0,
                       "fix_without_velocity": 0, "bad_input": 0, "missions": 0}

        self.imu_pub = self.create_publisher(Imu, "imu", VIEW_QOS)
        self.odom_pub = self.create_publisher(Odometry, "odom", VIEW_QOS)
        self.path_pub = self.create_publisher(Path, "path", LATCHED_QOS)
        self.markers_pub = self.create_publisher(MarkerArray, "markers", VIEW_QOS)
        self.create_subscription(Heading, "heading", self.on_heading, VIEW_INPUT_QOS)
        self.create_subscription(NavSatFix, "gps/fix", self.on_fix, VIEW_INPUT_QOS)
        self.create_subscription(TwistStamped, "gps/velocity", self.on_velocity, VIEW_INPUT_QOS)
        self.create_subscription(TrackError, "track_error", self.on_track_error, VIEW_INPUT_QOS)
        self.create_subscription(Mission, "mission", self.on_mission, LATCHED_QOS)
        where = f"origin {self.frame.origin_deg}" if self.frame else "origin at the first good fix"
        self.get_logger().info(f"map frame '{self.map_frame}': {where}; {len(self.lines)} mission lines")

    @staticmethod
    def _ns(seconds: float) -> int:
        return round(seconds * 1e9)

    def apply_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters (the values are read at each message; the noise and sample ages are kept here)."""
        self.noise = ViewNoise.from_parameters(self.p)
        self.matcher.set_max_ages(heading_max_age_ns=self._ns(self.p["heading_max_age_s"]),
                                  velocity_max_age_ns=self._ns(self.p["velocity_max_age_s"]))

    def _bad(self, what: str, exc: Exception) -> None:
        self.counts["bad_input"] += 1
        self.get_logger().warning(f"{what} dropped: {exc} ({self.counts['bad_input']} so far)", throttle_duration_sec=5.0)

    # --- heading -> imu ------------------------------------------------------

    def on_heading(self, msg: Heading) -> None:
        try:
            view = imu_view(msg.yaw_rad, msg.yaw_rate_rad_s, self.noise)
            self.matcher.heading(stamp_to_ns(msg.header.stamp), msg.yaw_rad, msg.yaw_rate_rad_s)
        except GeometryError as exc:
            self._bad("heading", exc)
            return
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = msg.header.stamp, self.base_frame
        _set_orientation(imu.orientation, view.orientation)
        imu.orientation_covariance = list(view.covariances.orientation)
        imu.angular_velocity.z = view.yaw_rate_rad_s
        imu.angular_velocity_covariance = list(view.covariances.angular_velocity)
        imu.linear_acceleration_covariance = list(view.covariances.linear_acceleration)
        self.imu_pub.publish(imu)
        self.counts["imu"] += 1
        self.try_odometry()

    # --- fix + velocity + heading -> odom, markers -----------------------------

    def on_velocity(self, msg: TwistStamped) -> None:
        try:
            self.matcher.velocity(stamp_to_ns(msg.header.stamp), msg.twist.linear.x, msg.twist.linear.y)
        except GeometryError as exc:
            self._bad("GPS velocity", exc)
            return
        self.try_odometry()

    def on_fix(self, msg: NavSatFix) -> None:
        if msg.status.status < NavSatStatus.STATUS_FIX:
            return  # no position to show
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self.frame is None:
            try:
                self.frame = MapFrame(msg.latitude, msg.longitude)
            except GeometryError as exc:
                self._bad("fix", exc)
                return
            self.get_logger().info(f"map frame '{self.map_frame}': origin at the first good fix {self.frame.origin_deg}")
        known = msg.position_covariance_type != NavSatFix.COVARIANCE_TYPE_UNKNOWN
        cov = fix_covariance(msg.position_covariance if known else None, position_std_m=self.noise.position_std_m)
        if (lacked := self.matcher.fix(stamp_ns, msg.latitude, msg.longitude, cov)) is not None:
            self.counts[f"fix_without_{lacked}"] += 1
        self.try_odometry()

    def try_odometry(self) -> None:
        """Publish the waiting fix's odometry once its heading and velocity (matched by stamp) are here."""
        if self.frame is None or (fix := self.matcher.take()) is None:
            return
        n = self.noise
        try:
            east, north = self.frame.position(fix.latitude_deg, fix.longitude_deg)
            view = odometry_view(
                east_m=east, north_m=north, position_covariance_enu=fix.position_covariance_m2, yaw_rad=fix.yaw_rad,
                yaw_rate_rad_s=fix.yaw_rate_rad_s, velocity_east_mps=fix.velocity_east_mps,
                velocity_north_mps=fix.velocity_north_mps, heading_std_rad=n.heading_std_rad,
                yaw_rate_std_rad_s=n.yaw_rate_std_rad_s, velocity_std_mps=n.velocity_std_mps,
                roll_pitch_std_rad=n.roll_pitch_std_rad, roll_pitch_rate_std_rad_s=n.roll_pitch_rate_std_rad_s,
            )
        except (GeometryError, ValueError) as exc:
            self._bad("fix", exc)
            return
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id = ns_to_stamp(fix.stamp_ns), self.map_frame
        odom.child_frame_id = self.base_frame
        pose = odom.pose.pose
        pose.position.x, pose.position.y = view.east_m, view.north_m
        _set_orientation(pose.orientation, view.orientation)
        odom.pose.covariance = list(view.pose_covariance)
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = view.forward_mps, view.port_mps
        odom.twist.twist.angular.z = view.yaw_rate_rad_s
        odom.twist.covariance = list(view.twist_covariance)
        self.odom_pub.publish(odom)
        self.counts["odom"] += 1
        self.last_odom, self.last_view = odom, view
        self.track.add(view.east_m, view.north_m)
        if markers_due(fix.stamp_ns, self.last_markers_ns, self._ns(self.p["markers_period_s"])):
            self.last_markers_ns = fix.stamp_ns
            self.publish_markers()

    # --- mission -----------------------------------------------------------------

    def on_mission(self, msg: Mission) -> None:
        try:
            lines = {int(m.id): GeoLine(int(m.id), m.start_latitude_deg, m.start_longitude_deg, m.end_latitude_deg,
                                        m.end_longitude_deg) for m in msg.lines}
        except GeometryError as exc:  # guidance checked it; a foreign publisher might not have
            self.counts["bad_input"] += 1
            self.get_logger().warning(f"mission ignored: {exc}")
            return
        self.lines = lines
        if self.frame is None and msg.lines:
            first = msg.lines[0]
            self.frame = MapFrame(first.start_latitude_deg, first.start_longitude_deg)
            self.get_logger().info(f"map frame '{self.map_frame}': origin {self.frame.origin_deg} (the mission's first line)")
        self.active_line_id = 0  # the next track error publishes the path of this mission's active line
        self.unknown_line_ids.clear()
        self.counts["missions"] += 1
        self.publish_markers()

    # --- track error -> path ---------------------------------------------------

    def on_track_error(self, msg: TrackError) -> None:
        line_id = int(msg.line_id)
        if line_id == self.active_line_id or line_id == 0:
            return
        line = self.lines.get(line_id)
        if line is None or self.frame is None:
            if line_id not in self.unknown_line_ids:
                self.unknown_line_ids.add(line_id)
                self.get_logger().warning(
                    f"line {line_id} is in no mission this node has (the `lines` parameter or guidance's mission): no path for it")
            return
        self.active_line_id = line_id
        path = Path()
        path.header.stamp, path.header.frame_id = msg.header.stamp, self.map_frame
        for view in path_poses(line, self.frame):
            pose = PoseStamped()
            pose.header = path.header
            pose.pose.position.x, pose.pose.position.y = view.east_m, view.north_m
            _set_orientation(pose.pose.orientation, view.orientation)
            path.poses.append(pose)
        self.path_pub.publish(path)
        self.counts["path"] += 1
        if self.last_odom is not None:
            self.publish_markers()

    # --- markers ---------------------------------------------------------------

    def _marker(self, view: MarkerView) -> Marker:
        marker = Marker()
        marker.header.frame_id = self.map_frame
        if self.last_odom is not None:
            marker.header.stamp = self.last_odom.header.stamp
        marker.ns, marker.id, marker.type, marker.action = view.ns, 0, _MARKER_TYPES[view.kind], Marker.ADD
        marker.pose.orientation.w = 1.0
        if view.pose is not None:
            marker.pose.position.x, marker.pose.position.y = view.pose.east_m, view.pose.north_m
            _set_orientation(marker.pose.orientation, view.pose.orientation)
        marker.scale.x, marker.scale.y, marker.scale.z = view.scale_m
        marker.color = ColorRGBA(r=view.color.r, g=view.color.g, b=view.color.b, a=view.color.a)
        marker.points = [Point(x=east, y=north) for east, north in view.points_m]
        marker.lifetime = Duration().to_msg()  # forever
        return marker

    def publish_markers(self) -> None:
        if self.frame is None:
            return
        views = marker_views(lines=self.lines.values(), active_line_id=self.active_line_id, frame=self.frame,
                             track_points_m=self.track.points, boat=self.last_view, boat_length_m=self.p["boat_length_m"])
        self.markers_pub.publish(MarkerArray(markers=[self._marker(view) for view in views]))
        self.counts["markers"] += 1


def main(args: list[str] | None = None) -> int:
    return run_node(StandardViewsNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
