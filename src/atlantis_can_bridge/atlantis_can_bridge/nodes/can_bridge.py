"""can_bridge: the only node that touches the CAN bus.

Publishes   /atlantis/gps/fix (sensor_msgs/NavSatFix), /atlantis/gps/velocity
            (geometry_msgs/TwistStamped, ENU), /atlantis/heading,
            /atlantis/rudder/angle, /atlantis/water_speed,
            /atlantis/wind/apparent, /atlantis/wing/tail (atlantis_msgs),
            each stamped with its frame's time; /diagnostics
            (diagnostic_msgs/DiagnosticArray): per module frame rate, age of
            the last frame, decode errors, heartbeat; the bus state; the
            rudder command gate.
Subscribes  /atlantis/rudder/command: checked, clamped and sent as the DBC's
            RudderCommand frame; without a valid command for
            `command_timeout_s` the bridge sends the safe command (hold).

A receive thread reads the bus and publishes; the executor thread sends
commands, heartbeats and diagnostics. A lost bus (bus-off, interface gone)
is reopened with back-off; bad frames are counted and dropped, never
published.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import NavSatFix, NavSatStatus

from atlantis_can_bridge.core.bus import BusConfig, ReconnectBackoff, is_bus_off
from atlantis_can_bridge.core.command_gate import GateDecision, RudderCommandGate
from atlantis_can_bridge.core.dbc import CanCodec, DecodedFrame
from atlantis_can_bridge.core.errors import FrameLengthError, SignalRangeError, UnknownFrameError
from atlantis_can_bridge.core.monitor import STALE_CYCLES, BusMonitor, Level, ModuleMonitor
from atlantis_gnc.ros import COMMAND_QOS, SENSOR_QOS, ParameterSpec, declare_parameters, run_node, stamp_to_ns
from atlantis_msgs.msg import ApparentWind, Heading, RudderAngle, RudderCommand, WaterSpeed, WingTail

__all__ = ["CanBridgeNode", "main", "PARAMETERS", "GPS_FIX_STATUS", "SENSOR_TOPICS"]

PARAMETERS = (
    ParameterSpec("interface", "socketcan", "python-can interface: socketcan on the boat, virtual or udp_multicast in tests", read_only=True),
    ParameterSpec("channel", "can0", "python-can channel (can0, vcan0, a virtual channel name, a multicast group)", read_only=True),
    ParameterSpec("bitrate", 1_000_000, "CAN bitrate, bit/s (interfaces that set it; socketcan's is set with ip link)", 10_000, 1_000_000, read_only=True),
    ParameterSpec("dbc_file", "", "CAN database; empty for the one shipped in atlantis_can_bridge/data", read_only=True),
    ParameterSpec("command_timeout_s", 0.5, "without a valid rudder command for this long the bridge sends hold, s", 0.05, 10.0),
    ParameterSpec("command_max_age_s", 1.0, "a command whose stamp (its measurement's time) is older is refused, s", 0.05, 10.0),
    ParameterSpec("diagnostics_period_s", 1.0, "period of /diagnostics, s", 0.1, 10.0, read_only=True),
    ParameterSpec("reconnect_initial_s", 0.1, "first delay before reopening a lost bus, s (doubles per failure)", 0.01, 10.0, read_only=True),
    ParameterSpec("reconnect_max_s", 5.0, "longest delay between attempts to reopen the bus, s", 0.1, 60.0, read_only=True),
    ParameterSpec("receive_timeout_s", 0.05, "bound on one wait for a frame (how fast the thread sees shutdown), s", 0.001, 1.0, read_only=True),
    ParameterSpec("gps_position_std_m", 0.36, "GPS position standard deviation reported in NavSatFix covariance, m", 0.0, 100.0),
)

GPS_FIX_STATUS = {0: NavSatStatus.STATUS_NO_FIX, 1: NavSatStatus.STATUS_FIX, 2: NavSatStatus.STATUS_GBAS_FIX,
                  3: NavSatStatus.STATUS_GBAS_FIX}
"""DBC GPS_Velocity.fix_status -> NavSatStatus.status."""


@dataclass(frozen=True)
class SensorTopic:
    """A DBC message published as one message type: its topic, frame id and {field: signal}."""

    topic: str
    msg_type: Any
    frame_id: str
    fields: dict[str, str]


SENSOR_TOPICS = {
    "Heading": SensorTopic("/atlantis/heading", Heading, "base_link", {"yaw_rad": "yaw_rad", "yaw_rate_rad_s": "yaw_rate_rad_s"}),
    "RudderAngle": SensorTopic("/atlantis/rudder/angle", RudderAngle, "rudder", {"angle_rad": "angle_rad"}),
    "HullSpeed": SensorTopic("/atlantis/water_speed", WaterSpeed, "base_link", {"speed_mps": "speed_mps"}),
    "ApparentWind": SensorTopic("/atlantis/wind/apparent", ApparentWind, "masthead",
                                {"speed_mps": "speed_mps", "angle_rad": "angle_rad"}),
    "WingTail": SensorTopic("/atlantis/wing/tail", WingTail, "wing", {"tail_angle_rad": "tail_angle_rad"}),
}
"""The sensor frames that map one to one onto our messages (GPS has its own handlers)."""

_HEARTBEAT_PREFIX = "Heartbeat_"
_SELF_MODULE = "GNC"


class CanBridgeNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__("can_bridge", **node_options)
        p = declare_parameters(self, PARAMETERS)
        self.p = p
        self.codec = CanCodec(p["dbc_file"] or None)
        self.bus_config = BusConfig(p["interface"], p["channel"], p["bitrate"])
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        low, high = self.codec.signal_range("RudderCommand", "rudder_rate_rad_s")
        self.gate = RudderCommandGate(min(-low, high), p["command_timeout_s"], p["command_max_age_s"])
        self.lock = threading.Lock()  # the bus handle
        self.stats_lock = threading.Lock()  # the monitors, shared with the diagnostics timer
        self.bus: can.BusABC | None = None
        self.backoff = ReconnectBackoff(p["reconnect_initial_s"], p["reconnect_max_s"])
        self.bus_monitor = BusMonitor()
        self.modules = self._module_monitors()
        self.sender_of = {self.codec.frame_id(name): self.codec.sender(name) for name in self.codec.message_names}
        self.gps_fix_status = NavSatStatus.STATUS_NO_FIX
        self.command_counter = 0
        self.heartbeat_counter = 0
        self.sent_frames = 0
        self.send_failures = 0

        self.fix_pub = self.create_publisher(NavSatFix, "/atlantis/gps/fix", SENSOR_QOS)
        self.velocity_pub = self.create_publisher(TwistStamped, "/atlantis/gps/velocity", SENSOR_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        self.handlers: dict[str, Callable[[DecodedFrame, Time], None]] = {
            "GPS_Position": self.on_gps_position, "GPS_Velocity": self.on_gps_velocity,
            **{name: self.publisher_for(spec) for name, spec in SENSOR_TOPICS.items()},
        }
        self.create_subscription(RudderCommand, "/atlantis/rudder/command", self.on_command, COMMAND_QOS)
        self.create_timer(self.codec.cycle_time_s("RudderCommand"), self.on_command_watchdog)
        self.create_timer(self.codec.cycle_time_s(f"{_HEARTBEAT_PREFIX}{_SELF_MODULE}"), self.on_heartbeat)
        self.create_timer(p["diagnostics_period_s"], self.on_diagnostics)

        self.stopping = threading.Event()
        self.receiver = threading.Thread(target=self.receive_loop, name="can_receive", daemon=True)
        self.receiver.start()
        self.get_logger().info(f"CAN bridge on {self.bus_config.describe()} with {self.codec.path.name}")

    def _module_monitors(self) -> dict[str, ModuleMonitor]:
        """A monitor per sending module but ours, from the DBC's cycle times."""
        rate: dict[str, float] = {}
        fastest: dict[str, float] = {}
        for name in self.codec.message_names:
            sender, cycle = self.codec.sender(name), self.codec.cycle_time_s(name)
            if sender == _SELF_MODULE:
                continue
            rate[sender] = rate.get(sender, 0.0) + (1.0 / cycle if math.isfinite(cycle) else 0.0)
            if not name.startswith(_HEARTBEAT_PREFIX):
                fastest[sender] = min(fastest.get(sender, math.inf), cycle)
        self.data_modules = set(fastest)
        return {
            name: ModuleMonitor(name, rate[name], STALE_CYCLES * fastest.get(name, self.codec.cycle_time_s(f"{_HEARTBEAT_PREFIX}{name}")))
            for name in sorted(rate)
        }

    # --- the bus -----------------------------------------------------------

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds / 1e9

    def ensure_bus(self) -> can.BusABC | None:
        with self.lock:
            if self.bus is not None:
                return self.bus
            if not self.backoff.due(time.monotonic()):
                return None
            try:
                self.bus = self.bus_config.open()
            except (can.CanError, OSError, ValueError) as exc:
                delay = self.backoff.failed(time.monotonic())
                self.bus_monitor.state, self.bus_monitor.last_error = "reconnecting", f"open failed: {exc}"
                self.get_logger().warning(f"cannot open {self.bus_config.describe()}: {exc}; retry in {delay:.2f} s")
                return None
            if self.bus_monitor.state != "closed":
                self.bus_monitor.reconnects += 1
                self.get_logger().info(f"bus {self.bus_config.describe()} reopened")
            self.backoff.succeeded()
            self.bus_monitor.state = "active"
            return self.bus

    def bus_lost(self, reason: str) -> None:
        with self.lock:
            bus, self.bus = self.bus, None
            self.bus_monitor.bus_errors += 1
            self.bus_monitor.state, self.bus_monitor.last_error = "reconnecting", reason
            self.backoff.failed(time.monotonic())
        if bus is not None:
            try:
                bus.shutdown()
            except (can.CanError, OSError) as exc:
                self.get_logger().warning(f"closing the lost bus: {exc}")
        self.get_logger().error(f"bus {self.bus_config.describe()} lost: {reason}; reopening with back-off")

    def receive_loop(self) -> None:
        timeout = self.p["receive_timeout_s"]
        while not self.stopping.is_set():
            bus = self.ensure_bus()
            if bus is None:
                self.stopping.wait(timeout)
                continue
            try:
                msg = bus.recv(timeout=timeout)
            except (can.CanError, OSError, ValueError) as exc:
                if not self.stopping.is_set():
                    self.bus_lost(f"receive failed: {exc}")
                continue
            if msg is not None:
                self.handle_frame(msg)

    def frame_stamp(self, msg: can.Message, now: Time) -> Time:
        """The frame's time on this node's clock: its receive timestamp (system time, as ROS time is
        off sim time); on sim time, the sim time now."""
        if self.use_sim_time or not msg.timestamp:
            return now
        return Time(nanoseconds=round(msg.timestamp * 1e9), clock_type=now.clock_type)

    def handle_frame(self, msg: can.Message) -> None:
        """Decode one frame and publish it; count and drop what is bad."""
        now = self.get_clock().now()  # one clock read per frame: monitors and stamp
        with self.stats_lock:
            frame = self.account(msg, now.nanoseconds / 1e9)
        if frame is not None:
            handler = self.handlers.get(frame.name)
            if handler is not None:
                handler(frame, self.frame_stamp(msg, now))

    def account(self, msg: can.Message, now_s: float) -> DecodedFrame | None:
        """Decode and count one frame; the sensor frame to publish, or None."""
        monitor = self.bus_monitor
        monitor.frames += 1
        if msg.is_error_frame:
            monitor.error_frames += 1
            if is_bus_off(msg):
                self.bus_lost("bus-off reported by the controller")
            return None
        if msg.is_extended_id or msg.is_remote_frame:
            monitor.unknown_ids += 1
            return None
        try:
            frame = self.codec.decode(msg.arbitration_id, bytes(msg.data))
        except UnknownFrameError:
            monitor.unknown_ids += 1
            return None
        except (FrameLengthError, SignalRangeError) as exc:
            module = self.modules.get(self.sender_of.get(msg.arbitration_id, ""))
            if module is not None:
                module.error("wrong_dlc" if isinstance(exc, FrameLengthError) else "out_of_range")
            return None
        module = self.modules.get(frame.sender)
        if module is None:
            return None  # our own module's frames (another GNC computer) are not sensor data
        if frame.name.startswith(_HEARTBEAT_PREFIX):
            module.heartbeat(int(frame.signals["counter"]), now_s, data_module=module.name in self.data_modules)
            return None
        module.frame(now_s)
        return frame

    # --- frames -> topics --------------------------------------------------

    def on_gps_position(self, frame: DecodedFrame, stamp: Time) -> None:
        fix = NavSatFix()
        fix.header.stamp, fix.header.frame_id = stamp.to_msg(), "gps"
        fix.status.status, fix.status.service = self.gps_fix_status, NavSatStatus.SERVICE_GPS
        fix.latitude, fix.longitude = frame.signals["latitude_deg"], frame.signals["longitude_deg"]
        fix.altitude = math.nan
        var = self.p["gps_position_std_m"] ** 2
        fix.position_covariance = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4 * var]
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_APPROXIMATED
        self.fix_pub.publish(fix)

    def on_gps_velocity(self, frame: DecodedFrame, stamp: Time) -> None:
        self.gps_fix_status = GPS_FIX_STATUS.get(int(frame.signals["fix_status"]), NavSatStatus.STATUS_NO_FIX)
        msg = TwistStamped()
        msg.header.stamp, msg.header.frame_id = stamp.to_msg(), "enu"
        msg.twist.linear.x, msg.twist.linear.y = frame.signals["velocity_east_mps"], frame.signals["velocity_north_mps"]
        self.velocity_pub.publish(msg)

    def publisher_for(self, spec: SensorTopic) -> Callable[[DecodedFrame, Time], None]:
        """Handler of a frame whose signals map one to one onto a message's fields."""
        publisher = self.create_publisher(spec.msg_type, spec.topic, SENSOR_QOS)

        def publish(frame: DecodedFrame, stamp: Time) -> None:
            msg = spec.msg_type(**{field: frame.signals[signal] for field, signal in spec.fields.items()})
            msg.header.stamp, msg.header.frame_id = stamp.to_msg(), spec.frame_id
            publisher.publish(msg)

        return publish

    # --- commands -> frames ------------------------------------------------

    def on_command(self, msg: RudderCommand) -> None:
        now_s = self.now_s()
        if now_s == 0.0:
            self.gate.rejected["clock_not_started"] += 1  # sim time before the first /clock
            return
        decision = self.gate.command(msg.rudder_rate_rad_s, msg.mode, stamp_to_ns(msg.header.stamp) / 1e9, now_s)
        if decision is None:
            self.get_logger().warning(
                f"rudder command refused ({msg.rudder_rate_rad_s!r} rad/s, mode {msg.mode}): {dict(self.gate.rejected)}",
                throttle_duration_sec=1.0,
            )
            return
        self.send_command(decision)

    def on_command_watchdog(self) -> None:
        now_s = self.now_s()
        if self.gate.expired(now_s):
            decision = self.gate.safe(now_s)
            self.get_logger().warning(f"sending the safe command (hold): {decision.reason}", throttle_duration_sec=5.0)
            self.send_command(decision)

    def send_command(self, decision: GateDecision) -> None:
        self.command_counter = (self.command_counter + 1) % 256
        self.send("RudderCommand", {"rudder_rate_rad_s": decision.rudder_rate_rad_s, "mode": int(decision.mode),
                                    "counter": self.command_counter})

    def on_heartbeat(self) -> None:
        self.heartbeat_counter = (self.heartbeat_counter + 1) % 256
        self.send(f"{_HEARTBEAT_PREFIX}{_SELF_MODULE}", {"counter": self.heartbeat_counter, "status": 0})

    def send(self, name: str, values: dict[str, float]) -> None:
        frame_id, data = self.codec.encode(name, values)
        bus = self.ensure_bus()
        if bus is None:
            self.send_failures += 1
            return
        try:
            bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False), timeout=0.01)
            self.sent_frames += 1
        except (can.CanError, OSError, ValueError) as exc:
            self.send_failures += 1
            self.bus_lost(f"send of {name} failed: {exc}")

    # --- diagnostics -------------------------------------------------------

    def on_diagnostics(self) -> None:
        now_s = self.now_s()
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        with self.stats_lock:
            healths = [module.health(now_s) for module in self.modules.values()]
        for h in healths:
            array.status.append(_status(
                f"can_bridge: {h.name}", h.level, h.message, f"can:{h.name}",
                frames=h.frames, rate_hz=f"{h.rate_hz:.1f}", expected_rate_hz=f"{h.expected_rate_hz:.1f}",
                age_s=f"{h.age_s:.3f}", decode_errors=sum(h.errors.values()),
                **{f"errors_{k}": v for k, v in h.errors.items()},
                heartbeat_counter=h.heartbeat_counter, heartbeat_frozen=h.heartbeat_frozen,
            ))
        b = self.bus_monitor
        array.status.append(_status(
            "can_bridge: bus", b.level(), b.state if not b.last_error else f"{b.state} (last error: {b.last_error})",
            self.bus_config.describe(), state=b.state, frames=b.frames, unknown_ids=b.unknown_ids,
            error_frames=b.error_frames, bus_errors=b.bus_errors, reconnects=b.reconnects,
            sent_frames=self.sent_frames, send_failures=self.send_failures,
        ))
        g = self.gate
        safe = g.last is not None and g.last.safe
        level = Level.WARN if safe or g.rejected else Level.OK
        message = f"SAFE COMMAND (hold): {g.last.reason}" if (safe and g.last) else "commands flowing"
        array.status.append(_status(
            "can_bridge: rudder command", level, message, "can:RUDDER_ACTUATOR",
            safe_hold=safe, safe_sent=g.safe_sent, clamped=g.clamped,
            last_valid_age_s=f"{now_s - g.last_valid_s:.3f}", **{f"rejected_{k}": v for k, v in g.rejected.items()},
        ))
        self.diagnostics_pub.publish(array)

    def on_shutdown(self) -> None:
        self.send_command(self.gate.safe(self.now_s()))

    def destroy_node(self) -> None:
        self.stopping.set()
        self.receiver.join(timeout=2.0)
        with self.lock:
            bus, self.bus = self.bus, None
        if bus is not None:
            bus.shutdown()
        super().destroy_node()


def _status(name: str, level: Level, message: str, hardware_id: str, **values: object) -> DiagnosticStatus:
    status = DiagnosticStatus(name=name, level=bytes([int(level)]), message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    return status


def main(args: list[str] | None = None) -> int:
    return run_node(CanBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
