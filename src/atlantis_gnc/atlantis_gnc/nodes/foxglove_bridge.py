"""foxglove_bridge: a live view of the boat in Foxglove, over the Foxglove WebSocket protocol (foxglove-sdk).

Topics are relative to the node's namespace (``atlantis`` by default; one bridge, on its own port, per boat).

Subscribes  gps/fix (sensor_msgs/NavSatFix), track_error (atlantis_msgs/TrackError),
            rudder/angle (atlantis_msgs/RudderAngle), rudder/command
            (atlantis_msgs/RudderCommand), controller/state (atlantis_msgs/ControllerState);
            best effort: a viewer never holds the GNC chain back;
            mission (atlantis_msgs/Mission, transient local): guidance's mission
Serves      ws://<host>:<port> (127.0.0.1:8765 by default: this machine only), subprotocols
            foxglove.sdk.v1 and foxglove.websocket.v1 (foxglove_front: foxglove-sdk
            takes only the first), the curated channels of atlantis_gnc.core.views.live_view:
            the boat on a map (foxglove.LocationFix), its GPS track and the mission's
            lines with the active one (foxglove.GeoJson), the cross-track and rudder
            plots and the controller state (JSON with a JSON Schema);
            and every ROS topic of the graph as foxglove_bridge serves it (foxglove_graph:
            CDR as received, ros2msg schema, subscribed only while a client is), every
            ROS service (foxglove_services: CDR calls), this node's parameters (get, set)

Open it in the Foxglove app: Open connection -> Foxglove WebSocket ->
ws://localhost:8765, then Layout -> Import from file -> foxglove/atlantis_layout.json.

Each message is logged with the stamp of its source message (sim time in a
simulation). The mission's lines are the `lines` parameter (line_guidance's)
until guidance publishes its mission, then each mission it takes (one sent by
SetMission included).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from foxglove.channels import GeoJsonChannel, LocationFixChannel
from foxglove.messages import GeoJson, LocationFix, LocationFixPositionCovarianceType, Timestamp
from foxglove.websocket import Capability
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus

import foxglove
from atlantis_gnc.core.views import TrackHistory, live_view, mission_lines
from atlantis_gnc.nodes.foxglove_front import SubprotocolFront
from atlantis_gnc.nodes.foxglove_graph import BridgeListener, NodeParameters, RosTopicRelay
from atlantis_gnc.nodes.foxglove_services import RosServiceRelay
from atlantis_gnc.nodes.standard_views import VIEW_INPUT_QOS
from atlantis_msgs.msg import ControllerState, Mission, RudderAngle, RudderCommand, TrackError
from atlantis_ros.graph import NodeSpec
from atlantis_ros.names import in_boat_namespace
from atlantis_ros.params import ParameterSpec, declare_parameters
from atlantis_ros.qos import LATCHED_QOS
from atlantis_ros.spin import run_node
from atlantis_ros.stamps import stamp_to_ns

__all__ = ["FoxgloveBridgeNode", "main", "PARAMETERS", "live_view_nodes", "LIVE_VIEW_SUBSCRIPTIONS"]

NODE_NAME = "foxglove_bridge"  # renamed by -r __node:=, it still takes its parameter file sections

_METRES_PER_DEG = 111_320.0  # along a meridian; only spaces the track's points
_COVARIANCE_TYPES = {
    NavSatFix.COVARIANCE_TYPE_UNKNOWN: LocationFixPositionCovarianceType.Unknown,
    NavSatFix.COVARIANCE_TYPE_APPROXIMATED: LocationFixPositionCovarianceType.Approximated,
    NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN: LocationFixPositionCovarianceType.DiagonalKnown,
    NavSatFix.COVARIANCE_TYPE_KNOWN: LocationFixPositionCovarianceType.Known,
}

_LIVE = " (live)"
PARAMETERS = (
    ParameterSpec("host", "127.0.0.1", "address the WebSocket server binds to: 127.0.0.1 serves this machine only; "
                  "0.0.0.0 every network the machine is on (read-only: the server starts once)", read_only=True),
    ParameterSpec("port", 8765, "TCP port of the WebSocket server; 0: any free port, logged (read-only: the server starts once)",
                  0, 65535, read_only=True),
    ParameterSpec("server_name", "atlantis", "the name the server gives Foxglove (read-only: the server starts once)", read_only=True),
    ParameterSpec("lines", [0.0], "the mission as line_guidance gets it: lat_a, lon_a, lat_b, lon_b (deg) per line; "
                  "[0.0] for none (read-only: the map is drawn from it at start)", read_only=True),
    ParameterSpec("track_max_points", 2000, "points of the GPS track at most, the oldest dropped (read-only: the track is sized at start)",
                  2, 1_000_000, read_only=True),
    ParameterSpec("track_min_spacing_m", 1.0, "a track point is kept this far from the last one kept, m (read-only: the track is set up at start)",
                  0.0, 1000.0, read_only=True),
    ParameterSpec("map_period_s", 1.0, "the track and the lines are sent once per this much fix time, s" + _LIVE,
                  0.0, 60.0),
    ParameterSpec("rudder_angle_period_s", 0.1, "the 100 Hz rudder angle is plotted once per this much time, s"
                  + _LIVE, 0.0, 10.0),
    ParameterSpec("graph_period_s", 2.0, "the ROS graph's topics are looked up (new ones advertised, gone ones "
                  "unadvertised) once per this much time, s (read-only: the timer is set at start)",
                  0.1, 3600.0, read_only=True),
    ParameterSpec("subscribe_period_s", 0.1, "a client's subscription to a ROS topic's channel (or its service call) "
                  "is acted on within this much time, s (read-only: the timer is set at start)", 0.01, 10.0, read_only=True),
)


def _ns(seconds: float) -> int:
    return round(seconds * 1e9)


def _timestamp(stamp_ns: int) -> Timestamp:
    return Timestamp(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)


class FoxgloveBridgeNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        self.p = declare_parameters(self, PARAMETERS, default_name=NODE_NAME)
        self.lines = [(line.line_id, line.start_latitude_deg, line.start_longitude_deg, line.end_latitude_deg,
                       line.end_longitude_deg) for line in mission_lines(self.p["lines"])]
        self.active_line_id = 0
        self.track: TrackHistory | None = None  # scaled at the first fix's latitude
        self.last_map_ns: int | None = None
        self.last_angle_ns: int | None = None
        self.counts = {"fixes": 0, "track_errors": 0, "rudder_angles": 0, "rudder_commands": 0, "states": 0,
                       "missions": 0}

        self.fox_context = foxglove.Context()
        self.relay, self.service_relay = RosTopicRelay(self, self.fox_context), RosServiceRelay(self)
        host, port = str(self.p["host"]), int(self.p["port"])
        try:  # the SDK's server on a private port, behind the front that takes both subprotocols
            self.server = foxglove.start_server(
                name=str(self.p["server_name"]), host="127.0.0.1", port=0, context=self.fox_context,
                capabilities=[Capability.Parameters, Capability.Services], supported_encodings=["cdr"],
                server_listener=BridgeListener(self.relay, NodeParameters(self)))
            self.service_relay.server = self.server
            self.front = SubprotocolFront(host=host, port=port, upstream_port=int(self.server.port))
        except Exception as exc:  # the SDK raises its own error types; say what failed, in one line
            if hasattr(self, "server"):
                self.server.stop()
            raise OSError(f"foxglove_bridge cannot serve on {host}:{port}: {exc}") from exc
        self.port = self.front.port
        self.location = LocationFixChannel(live_view.LOCATION_TOPIC, context=self.fox_context)
        self.track_channel = GeoJsonChannel(live_view.TRACK_TOPIC, context=self.fox_context)
        self.line_channel = GeoJsonChannel(live_view.LINE_TOPIC, context=self.fox_context)
        self.json_channels = {
            topic: foxglove.Channel(topic, schema=schema, context=self.fox_context)
            for topic, schema in live_view.JSON_SCHEMAS.items()
        }
        self.create_subscription(NavSatFix, "gps/fix", self.on_fix, VIEW_INPUT_QOS)
        self.create_subscription(TrackError, "track_error", self.on_track_error, VIEW_INPUT_QOS)
        self.create_subscription(RudderAngle, "rudder/angle", self.on_rudder_angle, VIEW_INPUT_QOS)
        self.create_subscription(RudderCommand, "rudder/command", self.on_rudder_command, VIEW_INPUT_QOS)
        self.create_subscription(ControllerState, "controller/state", self.on_controller_state, VIEW_INPUT_QOS)
        self.create_subscription(Mission, "mission", self.on_mission, LATCHED_QOS)
        self.discover()
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # housekeeping: runs in a simulation whose clock waits too
        self.create_timer(float(self.p["graph_period_s"]), self.discover, clock=steady)
        self.create_timer(float(self.p["subscribe_period_s"]), self.serve_requests, clock=steady)
        self.get_logger().info(f"Foxglove WebSocket server on ws://{host}:{self.port} ({len(self.lines)} mission lines)")

    def discover(self) -> None:
        """The graph's topics and services as channels and services, new ones added, gone ones removed."""
        self.relay.discover()
        self.service_relay.discover()

    def serve_requests(self) -> None:
        """What clients asked since the last call: subscriptions to ROS topics, service calls."""
        self.relay.reconcile()
        self.service_relay.tick()

    def on_shutdown(self) -> None:
        self.front.stop()
        self.server.stop()

    def destroy_node(self) -> None:
        self.front.stop()
        self.server.stop()
        self.relay.close()
        self.service_relay.close()
        super().destroy_node()  # type: ignore[no-untyped-call]  # rclpy's Node.destroy_node is unannotated

    def _log(self, topic: str, payload: dict[str, Any], stamp_ns: int) -> None:
        self.json_channels[topic].log(payload, log_time=stamp_ns)

    # --- the map -------------------------------------------------------------

    def on_fix(self, msg: NavSatFix) -> None:
        if msg.status.status < NavSatStatus.STATUS_FIX or not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)):
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        altitude = msg.altitude if math.isfinite(msg.altitude) else 0.0
        self.location.log(LocationFix(
            timestamp=_timestamp(stamp_ns), frame_id=msg.header.frame_id, latitude=msg.latitude,
            longitude=msg.longitude, altitude=altitude,
            position_covariance=[float(v) if math.isfinite(v) else 0.0 for v in msg.position_covariance],
            position_covariance_type=_COVARIANCE_TYPES.get(msg.position_covariance_type,
                                                           LocationFixPositionCovarianceType.Unknown),
        ), log_time=stamp_ns)
        self.counts["fixes"] += 1
        if self.track is None:
            scale = (_METRES_PER_DEG, _METRES_PER_DEG * math.cos(math.radians(msg.latitude)))
            self.track = TrackHistory(max_points=self.p["track_max_points"], min_spacing_m=self.p["track_min_spacing_m"],
                                      scale=scale)
        self.track.add(msg.latitude, msg.longitude)
        period_ns = _ns(self.p["map_period_s"])
        if self.last_map_ns is None or stamp_ns - self.last_map_ns >= period_ns or stamp_ns < self.last_map_ns:
            self.last_map_ns = stamp_ns
            self.publish_map(stamp_ns)

    def publish_map(self, stamp_ns: int) -> None:
        if self.track is not None and len(self.track) >= 2:
            self.track_channel.log(GeoJson(geojson=live_view.track_geojson(self.track.points)), log_time=stamp_ns)
        if self.lines:
            self.line_channel.log(GeoJson(geojson=live_view.lines_geojson(self.lines, self.active_line_id)),
                                  log_time=stamp_ns)

    def on_mission(self, msg: Mission) -> None:
        self.lines = [(int(line.id), line.start_latitude_deg, line.start_longitude_deg, line.end_latitude_deg,
                       line.end_longitude_deg) for line in msg.lines]
        self.active_line_id = 0  # the next track error names the active line of this mission
        self.counts["missions"] += 1
        self.publish_map(stamp_to_ns(msg.header.stamp))

    # --- plots and state ---------------------------------------------------------

    def on_track_error(self, msg: TrackError) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self._log(live_view.CROSS_TRACK_TOPIC, live_view.cross_track_payload(
            stamp_s=stamp_ns / 1e9, cross_track_m=msg.cross_track_m, azimuth_error_rad=msg.azimuth_error_rad,
            along_track_m=msg.along_track_m, speed_mps=msg.speed_mps, valid=msg.valid, line_id=msg.line_id,
            phase=msg.phase, position_source=msg.position_source, fix_lost_s=msg.fix_lost_s,
        ), stamp_ns)
        self.counts["track_errors"] += 1
        if msg.line_id != 0 and msg.line_id != self.active_line_id:
            self.active_line_id = int(msg.line_id)
            self.publish_map(stamp_ns)

    def on_rudder_angle(self, msg: RudderAngle) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        period_ns = _ns(self.p["rudder_angle_period_s"])
        if self.last_angle_ns is not None and 0 <= stamp_ns - self.last_angle_ns < period_ns:
            return
        self.last_angle_ns = stamp_ns
        self._log(live_view.RUDDER_ANGLE_TOPIC,
                  live_view.rudder_angle_payload(stamp_s=stamp_ns / 1e9, angle_rad=msg.angle_rad), stamp_ns)
        self.counts["rudder_angles"] += 1

    def on_rudder_command(self, msg: RudderCommand) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self._log(live_view.RUDDER_COMMAND_TOPIC, live_view.rudder_command_payload(
            stamp_s=stamp_ns / 1e9, rate_rad_s=msg.rudder_rate_rad_s, mode=msg.mode, saturated=msg.saturated,
        ), stamp_ns)
        self.counts["rudder_commands"] += 1

    def on_controller_state(self, msg: ControllerState) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self._log(live_view.CONTROLLER_STATE_TOPIC, live_view.controller_state_payload(
            stamp_s=stamp_ns / 1e9, status=msg.status, status_message=msg.status_message, failsafe=msg.failsafe,
            failsafe_reason=msg.failsafe_reason, saturated=msg.saturated, line_id=msg.line_id,
            rudder_rate_command_rad_s=msg.rudder_rate_command_rad_s,
        ), stamp_ns)
        self.counts["states"] += 1


LIVE_VIEW_SUBSCRIPTIONS = {
    "gps/fix": 2, "gps/velocity": 1, "heading": 1, "track_error": 2,
    "rudder/angle": 1, "rudder/command": 1, "controller/state": 1,
}
"""The subscriptions the two live-view nodes add to the graph (names relative to the boat's namespace): a simulator that waits for
'topic=count' subscribers before its first fix (plant_sim's start_after_subscribers) counts these too, or it
could start before the GNC chain is wired. With use_sim_time each node also subscribes to /clock."""


def live_view_nodes(params_dir: Path, *, lines_flat: Sequence[float], overlays: Sequence[Path] = (),
                    port: int | None = None, use_sim_time: bool = False) -> list[NodeSpec]:
    """The two live-view nodes of a run, for :meth:`atlantis_ros.graph.NodeGraph.start`.

    standard_views and foxglove_bridge with their parameter files (`overlays`
    after them), the mission guidance gets (`lines_flat`: line_guidance's
    `lines`), the bridge's `port` if given. Both take their stamps from their
    messages and need no clock; `use_sim_time` makes them /clock subscribers
    like the rest of a simulated graph (plant_sim's start_after_clock_subscribers
    counts every process of the graph).
    """
    lines = [float(v) for v in lines_flat] or [0.0]
    common: dict[str, object] = {"lines": lines, "use_sim_time": bool(use_sim_time)}
    bridge = dict(common) if port is None else {**common, "port": int(port)}
    return [
        NodeSpec("atlantis_gnc", "standard_views", [params_dir / "standard_views.yaml", *overlays], common),
        NodeSpec("atlantis_gnc", "foxglove_bridge", [params_dir / "foxglove_bridge.yaml", *overlays], bridge),
    ]


def main(args: list[str] | None = None) -> int:
    return run_node(FoxgloveBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
