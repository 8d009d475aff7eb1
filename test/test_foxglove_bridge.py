"""The foxglove_bridge node on real rclpy and DDS, and a WebSocket client speaking the Foxglove protocol to it.

The client (the `websockets` package) connects as the Foxglove app does
(subprotocol ``foxglove.sdk.v1``, foxglove-sdk's version of the Foxglove
WebSocket protocol) or as older clients do (``foxglove.websocket.v1``), reads
serverInfo and advertise, subscribes to channels and decodes the message data
(opcode 0x01, subscription id, log time, payload) that follows the ROS messages
the test publishes: the curated live-view channels, and the ROS topics' own
channels (CDR, decoded by rosbags from the advertised ros2msg schema alone).
The server binds only to 127.0.0.1. The node spins in a thread of its own; the test waits on
conditions, never on time.
"""

from __future__ import annotations

import asyncio
import json
import math
import struct
import threading
import time
from pathlib import Path

import pytest
import websockets
from geometry_msgs.msg import PointStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import NavSatFix, NavSatStatus
from std_msgs.msg import String
from std_srvs.srv import SetBool

from atlantis_gnc.core.navigation import LocalTangentPlane
from atlantis_gnc.core.views import live_view
from atlantis_gnc.nodes.foxglove_bridge import LIVE_VIEW_SUBSCRIPTIONS, FoxgloveBridgeNode, live_view_nodes
from atlantis_msgs.msg import ControllerState, Heading, Line, Mission, RudderAngle, RudderCommand, TrackError
from atlantis_ros.graph import node_graph
from atlantis_ros.names import BOAT_NAMESPACE, boat_topic
from atlantis_ros.qos import COMMAND_QOS, LATCHED_QOS, SENSOR_STREAM_QOS
from atlantis_ros.stamps import ns_to_stamp

SUBPROTOCOL = "foxglove.sdk.v1"
SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
POINT_TOPIC = "/elsewhere/point"  # a ROS topic outside the boat's namespace, of a type with dependencies
ORIGIN = (36.8, -121.8)
PLANE = LocalTangentPlane(*ORIGIN)
T0 = 1_000 * 1_000_000_000
PARAMS = Path(__file__).resolve().parent.parent / "params"
LIVE_TOPICS = {live_view.LOCATION_TOPIC, live_view.TRACK_TOPIC, live_view.LINE_TOPIC, *live_view.JSON_SCHEMAS}


def mission():
    ends = [((0.0, 0.0), (500.0, 0.0)), ((500.0, 30.0), (0.0, 30.0))]
    return [v for (a, b) in ends for v in (*PLANE.to_geodetic(*a)[:2], *PLANE.to_geodetic(*b)[:2])]


def protobuf_fields(data: bytes) -> dict[int, object]:
    """The top-level fields of a protobuf message: doubles (wire type 1) and bytes/strings (wire type 2)."""
    fields: dict[int, object] = {}
    i = 0

    def varint() -> int:
        nonlocal i
        shift = value = 0
        while True:
            byte = data[i]
            i += 1
            value |= (byte & 0x7F) << shift
            shift += 7
            if not byte & 0x80:
                return value

    while i < len(data):
        key = varint()
        number, wire = key >> 3, key & 7
        if wire == 0:
            fields[number] = varint()
        elif wire == 1:
            fields[number] = struct.unpack_from("<d", data, i)[0]
            i += 8
        elif wire == 2:
            n = varint()
            fields[number] = data[i:i + n]
            i += n
        elif wire == 5:
            i += 4
        else:
            raise AssertionError(f"unexpected protobuf wire type {wire}")
    return fields


class Spinner:
    """The node and the test's probe, spun in a thread while the test's asyncio client talks to the server."""

    def __init__(self, context, nodes):
        self.executor = SingleThreadedExecutor(context=context)
        for node in nodes:
            self.executor.add_node(node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.stop.set()
        self.thread.join(timeout=10.0)


class Probe:
    """Plays the bridge, guidance and the controller: publishes what the live view shows."""

    def __init__(self, context):
        self.node = Node("probe", context=context)
        self.pubs = {
            "fix": self.node.create_publisher(NavSatFix, "/atlantis/gps/fix", SENSOR_STREAM_QOS),
            "error": self.node.create_publisher(TrackError, "/atlantis/track_error", COMMAND_QOS),
            "angle": self.node.create_publisher(RudderAngle, "/atlantis/rudder/angle", SENSOR_STREAM_QOS),
            "command": self.node.create_publisher(RudderCommand, "/atlantis/rudder/command", COMMAND_QOS),
            "state": self.node.create_publisher(ControllerState, "/atlantis/controller/state", COMMAND_QOS),
        }
        self.point = self.node.create_publisher(PointStamped, POINT_TOPIC, SENSOR_STREAM_QOS)  # nobody's, until asked
        self.step = 0

    def publish_all(self):
        """One more GNC step's messages (the stamps move on, so no rate limit hides them)."""
        self.step += 1
        stamp = ns_to_stamp(T0 + self.step * 200_000_000)
        lat, lon, _ = PLANE.to_geodetic(100.0 + 2.0 * self.step, 1.5)
        fix = NavSatFix(latitude=lat, longitude=lon, altitude=math.nan)
        fix.header.stamp, fix.status.status = stamp, NavSatStatus.STATUS_GBAS_FIX
        self.pubs["fix"].publish(fix)
        error = TrackError(line_id=1, valid=True, cross_track_m=1.25, azimuth_error_rad=math.radians(-4.0),
                           along_track_m=100.0, speed_mps=2.0, position_source=TrackError.SOURCE_DEAD_RECKONING,
                           fix_lost_s=0.6)
        error.header.stamp = stamp
        self.pubs["error"].publish(error)
        angle = RudderAngle(angle_rad=math.radians(3.0))
        angle.header.stamp = stamp
        self.pubs["angle"].publish(angle)
        command = RudderCommand(mode=RudderCommand.MODE_SAFE, rudder_rate_rad_s=math.radians(-2.0), saturated=True)
        command.header.stamp = stamp
        self.pubs["command"].publish(command)
        state = ControllerState(status=ControllerState.STATUS_ACTIVE, failsafe=ControllerState.FAILSAFE_HEADING_HOLD,
                                failsafe_reason="fix lost 12.0 s", saturated=True, line_id=1)
        state.header.stamp = stamp
        self.pubs["state"].publish(state)
        point = PointStamped()
        point.header.stamp, point.header.frame_id = stamp, "map"
        point.point.x, point.point.y, point.point.z = float(self.step), -2.5, 0.125
        self.point.publish(point)


async def handshake(url: str, want_topics: set[str], timeout_s: float = 30.0, subprotocol: str = SUBPROTOCOL):
    """Connect; return (socket, serverInfo, {topic: channel}) once every wanted channel is advertised."""
    ws = await websockets.connect(url, subprotocols=[subprotocol], open_timeout=timeout_s, max_size=None)
    info, channels = None, {}
    async with asyncio.timeout(timeout_s):
        while info is None or not want_topics <= set(channels):
            message = await ws.recv()
            if isinstance(message, bytes):
                continue
            data = json.loads(message)
            if data["op"] == "serverInfo":
                info = data
            elif data["op"] == "advertise":
                channels.update({c["topic"]: c for c in data["channels"]})
    return ws, info, channels


async def messages_until(ws, probe: Probe, subscriptions: dict[int, str], wanted, timeout_s: float = 60.0):
    """Publish ROS messages until `wanted(got)` holds; return {topic: [(log_time, payload), ...]}. `timeout_s` (wall)
    bounds a hang; its error names the subscriptions that got nothing (discovery is slow on a loaded machine)."""
    got: dict[str, list[tuple[int, bytes]]] = {topic: [] for topic in subscriptions.values()}
    deadline = time.monotonic() + timeout_s
    while not wanted(got):
        assert time.monotonic() < deadline, (f"no wanted messages within {timeout_s:g} s; nothing on "
                                             f"{sorted(topic for topic, m in got.items() if not m)}")
        probe.publish_all()
        try:
            message = await asyncio.wait_for(ws.recv(), timeout=0.2)
        except TimeoutError:
            continue
        while True:
            if isinstance(message, bytes) and message[0] == 0x01:
                _, sub_id, log_time = struct.unpack_from("<BIQ", message)
                got[subscriptions[sub_id]].append((log_time, message[13:]))
            try:
                message = await asyncio.wait_for(ws.recv(), timeout=0.01)
            except TimeoutError:
                break
    return got


def line_geojson(payload: bytes) -> dict:
    return json.loads(protobuf_fields(payload)[1].decode())  # foxglove.GeoJSON: geojson = 1


def line_1_active(got) -> bool:
    return any(line_geojson(p)["features"][0]["properties"]["active"] for _, p in got[live_view.LINE_TOPIC])


@pytest.fixture
def bridge(ros_context):
    node = FoxgloveBridgeNode(context=ros_context, parameter_overrides=[
        Parameter("port", value=0), Parameter("lines", value=mission()), Parameter("map_period_s", value=0.0),
        Parameter("graph_period_s", value=0.2)])
    probe = Probe(ros_context)
    spinner = Spinner(ros_context, [node, probe.node])
    try:
        deadline = time.monotonic() + 20.0
        while not all(p.get_subscription_count() > 0 for p in probe.pubs.values()):
            assert time.monotonic() < deadline, "the bridge never subscribed"
            time.sleep(0.01)  # waiting on discovery, a condition; the spinner thread does the work
        yield node, probe
    finally:
        spinner.close()
        node.destroy_node()
        probe.node.destroy_node()


def test_channels_advertised_and_messages_flow(bridge):
    node, probe = bridge
    assert node.p["host"] == "127.0.0.1"

    async def session():
        ws, info, channels = await handshake(f"ws://127.0.0.1:{node.port}", LIVE_TOPICS)
        try:
            assert ws.subprotocol == SUBPROTOCOL
            assert info["name"] == "atlantis"
            assert channels[live_view.LOCATION_TOPIC]["schemaName"] == "foxglove.LocationFix"
            assert channels[live_view.LOCATION_TOPIC]["encoding"] == "protobuf"
            assert channels[live_view.LINE_TOPIC]["schemaName"] == "foxglove.GeoJSON"
            for topic, schema in live_view.JSON_SCHEMAS.items():
                channel = channels[topic]
                assert (channel["encoding"], channel["schemaEncoding"]) == ("json", "jsonschema")
                assert set(json.loads(channel["schema"])["properties"]) == set(schema["properties"])
            wanted = [live_view.LOCATION_TOPIC, live_view.LINE_TOPIC, live_view.CROSS_TRACK_TOPIC,
                      live_view.RUDDER_ANGLE_TOPIC, live_view.RUDDER_COMMAND_TOPIC, live_view.CONTROLLER_STATE_TOPIC]
            subscriptions = {i + 1: topic for i, topic in enumerate(wanted)}
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": sub_id, "channelId": channels[topic]["id"]} for sub_id, topic in subscriptions.items()]}))
            return await messages_until(ws, probe, subscriptions,
                                        lambda got: all(got.values()) and line_1_active(got))
        finally:
            await ws.close()

    everything = asyncio.run(session())
    got = {topic: messages[0] for topic, messages in everything.items()}
    log_time, xte = got[live_view.CROSS_TRACK_TOPIC]
    xte = json.loads(xte)
    assert log_time == round(xte["stamp_s"] * 1e9) and log_time > T0  # logged at the source message's stamp
    assert xte["cross_track_m"] == 1.25 and xte["azimuth_error_deg"] == pytest.approx(-4.0)
    assert xte["position_source"] == "DEAD_RECKONING" and xte["fix_lost_s"] == pytest.approx(0.6)
    assert json.loads(got[live_view.RUDDER_ANGLE_TOPIC][1])["angle_deg"] == pytest.approx(3.0)
    command = json.loads(got[live_view.RUDDER_COMMAND_TOPIC][1])
    assert command["rate_deg_s"] == pytest.approx(-2.0) and command["mode"] == "SAFE" and command["saturated"]
    state = json.loads(got[live_view.CONTROLLER_STATE_TOPIC][1])
    assert (state["status"], state["failsafe"], state["failsafe_reason"], state["saturated"]) == (
        "ACTIVE", "HEADING_HOLD", "fix lost 12.0 s", True)
    fix = protobuf_fields(got[live_view.LOCATION_TOPIC][1])
    lat, lon = fix[1], fix[2]  # foxglove.LocationFix: latitude = 1, longitude = 2
    east, north, _ = PLANE.to_enu(lat, lon)
    assert north == pytest.approx(1.5, abs=1e-3) and east > 100.0
    lines = line_geojson(everything[live_view.LINE_TOPIC][-1][1])  # the track errors made line 1 active
    assert [f["properties"]["line_id"] for f in lines["features"]] == [1, 2]
    assert [f["properties"]["active"] for f in lines["features"]] == [True, False]


def typestore(schema: str, schema_name: str):
    """rosbags' types from an advertised ros2msg schema alone (an empty store), and the root type's name there
    (rosbags names a service's ``pkg/srv/Type_Request`` ``pkg/srv/msg/Type_Request``)."""
    store = get_typestore(Stores.EMPTY)
    types = get_types_from_msg(schema, schema_name)
    store.register(types)
    package, _, name = schema_name.partition("/")
    return store, next(t for t in types if t.startswith(package + "/") and t.endswith("/" + name.rpartition("/")[2]))


def decode(channel: dict, payload: bytes):
    """A ROS channel's CDR payload, decoded by rosbags from the channel's advertised schema alone."""
    store, name = typestore(channel["schema"], channel["schemaName"])
    return store.deserialize_cdr(payload, name)


def wait_for(condition, what: str, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.01)  # waiting on a condition; the spinner thread does the work


@pytest.mark.parametrize("subprotocol", SUBPROTOCOLS)
def test_ros_topics_are_channels_with_their_cdr_and_schema(bridge, subprotocol):
    """Each subprotocol connects; a ROS topic in and one beyond the boat's namespace are ros2msg/cdr channels,
    relayed only while subscribed; their payloads decode, with the schema advertised, to what was published;
    a curated channel still flows beside them."""
    node, probe = bridge
    ros_topics = {POINT_TOPIC, "/atlantis/track_error"}

    async def session():
        ws, info, channels = await handshake(f"ws://127.0.0.1:{node.port}", LIVE_TOPICS | ros_topics,
                                             subprotocol=subprotocol)
        try:
            assert ws.subprotocol == subprotocol and info["name"] == "atlantis"
            assert not node.relay.subscriptions  # advertised, not subscribed: nobody asked yet
            wanted = [POINT_TOPIC, "/atlantis/track_error", live_view.CROSS_TRACK_TOPIC]
            subscriptions = {i + 1: topic for i, topic in enumerate(wanted)}
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": sub_id, "channelId": channels[topic]["id"]} for sub_id, topic in subscriptions.items()]}))
            got = await messages_until(ws, probe, subscriptions, lambda got: all(got.values()))
            relayed = len(node.relay.subscriptions)
            await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [1, 2]}))
            await asyncio.to_thread(wait_for, lambda: not node.relay.subscriptions, "the relay kept its subscriptions")
            return channels, got, relayed
        finally:
            await ws.close()

    channels, got, relayed = asyncio.run(session())
    assert relayed == 2
    point_channel, error_channel = channels[POINT_TOPIC], channels["/atlantis/track_error"]
    for channel, type_name in ((point_channel, "geometry_msgs/msg/PointStamped"),
                               (error_channel, "atlantis_msgs/msg/TrackError")):
        assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == ("cdr", "ros2msg", type_name)
        assert "=" * 80 + "\nMSG: std_msgs/Header\n" in channel["schema"]
    log_time, payload = got[POINT_TOPIC][-1]
    point = decode(point_channel, payload)
    assert point.header.frame_id == "map" and (point.point.y, point.point.z) == (-2.5, 0.125)
    assert point.point.x == float(point.point.x) >= 1.0 and log_time > 0
    sent_ns = T0 + round(point.point.x) * 200_000_000  # the step the probe published it at
    assert point.header.stamp.sec * 1_000_000_000 + point.header.stamp.nanosec == sent_ns
    error = decode(error_channel, got["/atlantis/track_error"][-1][1])
    assert (error.line_id, error.valid, error.cross_track_m, error.position_source) == (
        1, True, 1.25, TrackError.SOURCE_DEAD_RECKONING)
    assert error.fix_lost_s == pytest.approx(0.6) and error.azimuth_error_rad == pytest.approx(math.radians(-4.0))
    assert json.loads(got[live_view.CROSS_TRACK_TOPIC][0][1])["cross_track_m"] == 1.25


def test_a_topic_gone_from_the_graph_is_unadvertised(bridge):
    node, probe = bridge
    publisher = probe.node.create_publisher(String, "/elsewhere/brief", COMMAND_QOS)

    async def session():
        ws, _, channels = await handshake(f"ws://127.0.0.1:{node.port}", {"/elsewhere/brief"})
        try:
            probe.node.destroy_publisher(publisher)
            async with asyncio.timeout(30.0):
                while True:
                    reply = await ws.recv()
                    data = json.loads(reply) if isinstance(reply, str) else {}
                    if data.get("op") == "unadvertise" and channels["/elsewhere/brief"]["id"] in data["channelIds"]:
                        return channels
        finally:
            await ws.close()

    channels = asyncio.run(session())
    assert channels["/elsewhere/brief"]["schemaName"] == "std_msgs/msg/String"
    assert ("/elsewhere/brief", "std_msgs/msg/String") not in node.relay.channels


def test_a_latched_topic_is_relayed_transient_local(bridge):
    """A transient-local publisher's last message reaches a client that subscribes after it was sent."""
    node, probe = bridge
    publisher = probe.node.create_publisher(String, "/latched/note", LATCHED_QOS)
    publisher.publish(String(data="sent before anyone asked"))

    async def session():
        ws, _, channels = await handshake(f"ws://127.0.0.1:{node.port}", {"/latched/note"})
        try:
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 7, "channelId": channels["/latched/note"]["id"]}]}))
            async with asyncio.timeout(30.0):
                while not isinstance(message := await ws.recv(), bytes) or message[0] != 0x01:
                    pass  # the probe publishes nothing more: only the latched message can come
            return channels["/latched/note"], message
        finally:
            await ws.close()

    channel, message = asyncio.run(session())
    assert struct.unpack_from("<I", message, 1)[0] == 7
    assert decode(channel, message[13:]).data == "sent before anyone asked"


def test_a_ros_service_is_called_from_foxglove_with_cdr(bridge):
    """A service of the graph is advertised with ros2msg request and response schemas; a call, encoded from the
    request schema alone, reaches the ROS server, and the answer decodes with the response schema."""
    node, probe = bridge
    asked: list[bool] = []

    def toggle(request, response):
        asked.append(request.data)
        response.success, response.message = True, f"set to {request.data}"
        return response

    probe.node.create_service(SetBool, "/elsewhere/toggle", toggle)

    async def session():
        ws, _, _ = await handshake(f"ws://127.0.0.1:{node.port}", set(), subprotocol="foxglove.websocket.v1")
        try:
            async with asyncio.timeout(30.0):
                service = None
                while service is None:
                    reply = await ws.recv()
                    if isinstance(reply, str) and json.loads(reply)["op"] == "advertiseServices":
                        service = next((s for s in json.loads(reply)["services"] if s["name"] == "/elsewhere/toggle"),
                                       None)
                store, name = typestore(service["request"]["schema"], service["request"]["schemaName"])
                payload = store.serialize_cdr(store.types[name](data=True), name)
                await ws.send(struct.pack("<BIII", 0x02, service["id"], 42, 3) + b"cdr" + payload)
                while not isinstance(answer := await ws.recv(), bytes) or answer[0] != 0x03:
                    pass
            return service, answer
        finally:
            await ws.close()

    service, answer = asyncio.run(session())
    assert service["type"] == "std_srvs/srv/SetBool"
    assert (service["request"]["schemaEncoding"], service["request"]["encoding"]) == ("ros2msg", "cdr")
    _, service_id, call_id, n = struct.unpack_from("<BIII", answer)
    assert (service_id, call_id, answer[13:13 + n]) == (service["id"], 42, b"cdr")
    assert service["response"]["schemaName"] == "std_srvs/srv/SetBool_Response"
    store, name = typestore(service["response"]["schema"], service["response"]["schemaName"])
    decoded = store.deserialize_cdr(answer[13 + n:], name)
    assert asked == [True] and (decoded.success, decoded.message) == (True, "set to True")


def test_the_node_s_parameters_get_and_set_over_the_protocol(bridge):
    node, _ = bridge
    prefix = "/atlantis/foxglove_bridge."

    async def request(ws, message):
        await ws.send(json.dumps(message))
        async with asyncio.timeout(30.0):
            while True:
                reply = await ws.recv()
                if isinstance(reply, str) and json.loads(reply)["op"] == "parameterValues":
                    return {p["name"]: p["value"] for p in json.loads(reply)["parameters"]}

    async def session():
        ws, info, _ = await handshake(f"ws://127.0.0.1:{node.port}", set(), subprotocol="foxglove.websocket.v1")
        try:
            everything = await request(ws, {"op": "getParameters", "parameterNames": [], "id": "all"})
            changed = await request(ws, {"op": "setParameters", "id": "set", "parameters": [
                {"name": prefix + "rudder_angle_period_s", "value": 0.5}, {"name": prefix + "host", "value": "0.0.0.0"}]})
            return info, everything, changed
        finally:
            await ws.close()

    info, everything, changed = asyncio.run(session())
    assert "parameters" in info["capabilities"]
    assert everything[prefix + "host"] == "127.0.0.1" and everything[prefix + "graph_period_s"] == 0.2
    assert everything[prefix + "lines"] == pytest.approx(mission())
    assert changed == {prefix + "rudder_angle_period_s": 0.5, prefix + "host": "127.0.0.1"}  # host is read-only
    assert node.p["rudder_angle_period_s"] == 0.5


def test_a_mission_guidance_publishes_is_the_map_s_lines(bridge):
    """A mission sent by SetMission reaches the map through guidance's latched `mission` topic."""
    node, probe = bridge
    lat_a, lon_a, _ = PLANE.to_geodetic(0.0, 100.0)
    lat_b, lon_b, _ = PLANE.to_geodetic(0.0, 400.0)
    publisher = probe.node.create_publisher(Mission, "/atlantis/mission", LATCHED_QOS)  # as line_guidance does
    publisher.publish(Mission(lines=[Line(id=5, start_latitude_deg=lat_a, start_longitude_deg=lon_a,
                                          end_latitude_deg=lat_b, end_longitude_deg=lon_b)]))
    deadline = time.monotonic() + 20.0
    while node.counts["missions"] < 1:
        assert time.monotonic() < deadline, "the bridge never took the mission"
        time.sleep(0.01)  # waiting on delivery, a condition; the spinner thread does the work

    def line_5_shown(got) -> bool:
        return any([f["properties"]["line_id"] for f in line_geojson(p)["features"]] == [5]
                   for _, p in got[live_view.LINE_TOPIC])

    async def session():
        ws, _, channels = await handshake(f"ws://127.0.0.1:{node.port}", LIVE_TOPICS)
        try:
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": channels[live_view.LINE_TOPIC]["id"]}]}))
            return await messages_until(ws, probe, {1: live_view.LINE_TOPIC}, line_5_shown)
        finally:
            await ws.close()

    got = asyncio.run(session())
    lines = next(line_geojson(p) for _, p in got[live_view.LINE_TOPIC]
                 if [f["properties"]["line_id"] for f in line_geojson(p)["features"]] == [5])
    (lon0, lat0), (lon1, lat1) = lines["features"][0]["geometry"]["coordinates"]
    assert (lat0, lon0, lat1, lon1) == pytest.approx((lat_a, lon_a, lat_b, lon_b), abs=1e-9)


def test_the_layout_opens_only_advertised_channels(bridge):
    node, _ = bridge

    async def session():
        ws, _, channels = await handshake(f"ws://127.0.0.1:{node.port}", LIVE_TOPICS)
        await ws.close()
        return set(channels)

    advertised = asyncio.run(session())
    layout = json.loads((Path(__file__).resolve().parent.parent / "foxglove" / "atlantis_layout.json").read_text())
    used = set()
    for config in layout["configById"].values():
        paths = [p["value"] for p in config.get("paths", [])] + [config.get("topicPath", ""), config.get("followTopic", "")]
        used |= {path.split(".")[0] for path in paths if path}
    assert used and used <= advertised


def test_a_taken_port_is_one_clean_error(bridge, ros_context):
    node, _ = bridge
    with pytest.raises(OSError, match=f"foxglove_bridge cannot serve on 127.0.0.1:{node.port}"):
        FoxgloveBridgeNode(context=ros_context, parameter_overrides=[Parameter("port", value=node.port)])


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_view_nodes_run_as_processes(e2e_env, ros_context, tmp_path):
    """Both nodes as the demo starts them (their executables, parameter files, the mission), across processes."""
    from sensor_msgs.msg import Imu

    port = free_port()
    probe = Node("probe", context=ros_context)
    heading_pub = probe.create_publisher(Heading, "/atlantis/heading", SENSOR_STREAM_QOS)
    imus: list[Imu] = []
    probe.create_subscription(Imu, "/atlantis/imu", imus.append, 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    with node_graph(tmp_path / "logs", e2e_env) as graph:
        for spec in live_view_nodes(PARAMS, lines_flat=mission(), port=port, use_sim_time=True):
            graph.start(spec)
        deadline = time.monotonic() + 60.0
        while not imus:
            assert time.monotonic() < deadline, graph.log_tail("standard_views")
            graph.check_alive()
            msg = Heading(yaw_rad=0.5, yaw_rate_rad_s=0.0)
            msg.header.stamp = ns_to_stamp(T0)
            heading_pub.publish(msg)
            executor.spin_once(timeout_sec=0.1)

        async def session():
            async with asyncio.timeout(60.0):
                while True:  # the process may not listen yet
                    try:  # as an older client would (the front renames its subprotocol for the SDK)
                        ws, info, channels = await handshake(f"ws://127.0.0.1:{port}", LIVE_TOPICS | {"/atlantis/heading"},
                                                             subprotocol="foxglove.websocket.v1")
                        break
                    except OSError:
                        graph.check_alive()
                        await asyncio.sleep(0.2)
            try:  # a ROS topic's channel, relayed by the node as it spins in the executor the demo uses
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": 3, "channelId": channels["/atlantis/heading"]["id"]}]}))
                async with asyncio.timeout(60.0):
                    while True:
                        msg = Heading(yaw_rad=0.75, yaw_rate_rad_s=0.0)
                        msg.header.stamp = ns_to_stamp(T0)
                        heading_pub.publish(msg)
                        try:
                            message = await asyncio.wait_for(ws.recv(), timeout=0.2)
                        except TimeoutError:
                            continue
                        if isinstance(message, bytes) and message[0] == 0x01:
                            break
            finally:
                await ws.close()
            return info, channels, decode(channels["/atlantis/heading"], message[13:])

        # what a simulator waiting for its GNC chain's subscribers must count in
        wanted = {**{boat_topic(BOAT_NAMESPACE, t): n for t, n in LIVE_VIEW_SUBSCRIPTIONS.items()}, "/clock": 2}
        deadline = time.monotonic() + 60.0
        while any(probe.count_subscribers(topic) < n for topic, n in wanted.items()):
            assert time.monotonic() < deadline, {t: probe.count_subscribers(t) for t in wanted}
            executor.spin_once(timeout_sec=0.1)
        assert {t: probe.count_subscribers(t) for t in wanted} == wanted

        info, channels, heading = asyncio.run(session())
        assert info["name"] == "atlantis" and set(channels) >= LIVE_TOPICS
        assert heading.yaw_rad == 0.75 and channels["/atlantis/heading"]["schemaName"] == "atlantis_msgs/msg/Heading"
        assert 2.0 * math.atan2(imus[0].orientation.z, imus[0].orientation.w) == pytest.approx(0.5)
        codes = graph.stop()
    assert codes == {"standard_views": 0, "foxglove_bridge": 0}
    probe.destroy_node()


def test_parameters_live_or_read_only(bridge):
    node, _ = bridge
    assert not node.set_parameters([Parameter("host", value="0.0.0.0")])[0].successful  # read-only: bound at start
    assert not node.set_parameters([Parameter("map_period_s", value=-1.0)])[0].successful
    assert node.set_parameters([Parameter("rudder_angle_period_s", value=0.5)])[0].successful
    assert node.p["rudder_angle_period_s"] == 0.5 and node.p["host"] == "127.0.0.1"  # what the next message uses
