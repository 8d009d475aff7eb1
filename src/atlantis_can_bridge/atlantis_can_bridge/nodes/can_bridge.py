"""can_bridge: the only node that touches the CAN bus.

Publishes   /atlantis/gps/fix (sensor_msgs/NavSatFix), /atlantis/gps/velocity
            (geometry_msgs/TwistStamped, ENU), /atlantis/heading,
            /atlantis/rudder/angle, /atlantis/water_speed,
            /atlantis/wind/apparent, /atlantis/wing/tail (atlantis_msgs),
            each stamped with its frame's time (`stamp_source`: the receive
            time on the wall clock; on sim time the bus time of the frame, from
            the simulator's BusTime frames, so stamps do not depend on the
            machine's load); a NavSatFix is published once its epoch's
            GPS_Velocity frame (which carries the fix status) has come, with
            that status; /diagnostics
            (diagnostic_msgs/DiagnosticArray): per module frame rate, age of
            the last frame, decode errors, heartbeat; the bus state; the
            rudder command gate.
Subscribes  /atlantis/rudder/command: checked, clamped and sent as the DBC's
            RudderCommand frame (with its rolling counter, the stamp of the
            measurement it answers and its CRC-8); without a valid command for
            `command_timeout_s` the bridge sends the safe command (hold).

A receive thread reads the bus and publishes; the executor thread sends
commands, heartbeats and diagnostics. A lost bus (bus-off, interface gone)
is reopened with back-off; bad frames are counted and dropped, never
published.
"""

from __future__ import annotations

import math
import sys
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

from atlantis_can_bridge.core.bus import BusConfig, ReconnectBackoff, enlarge_receive_buffer, is_bus_off
from atlantis_can_bridge.core.command_gate import GateDecision, RudderCommandGate
from atlantis_can_bridge.core.dbc import CanCodec, DecodedFrame
from atlantis_can_bridge.core.errors import FrameLengthError, SignalRangeError, UnknownFrameError
from atlantis_can_bridge.core.monitor import STALE_CYCLES, BusMonitor, Level, ModuleMonitor
from atlantis_can_bridge.core.rudder_frame import RUDDER_COMMAND, rudder_command_frame
from atlantis_gnc.ros import (
    COMMAND_QOS,
    SENSOR_QOS,
    SENSOR_STREAM_QOS,
    ParameterSpec,
    declare_parameters,
    run_node,
    stamp_to_ns,
)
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
    ParameterSpec("receive_buffer_bytes", 4_194_304, "kernel receive buffer asked for on the bus socket, bytes: bursts "
                  "wait there instead of being dropped", 65_536, 268_435_456, read_only=True),
    ParameterSpec("stamp_source", "auto", "frame stamps: receive_time, bus_time (the last BusTime frame) or auto "
                  "(bus_time on sim time, else receive_time)", read_only=True),
    ParameterSpec("gps_position_std_m", 0.36, "GPS position standard deviation reported in NavSatFix covariance, m", 0.0, 100.0),
)

GPS_FIX_STATUS = {0: NavSatStatus.STATUS_NO_FIX, 1: NavSatStatus.STATUS_FIX, 2: NavSatStatus.STATUS_GBAS_FIX,
                  3: NavSatStatus.STATUS_GBAS_FIX}
"""DBC GPS_Velocity.fix_status -> NavSatStatus.status."""


@dataclass(frozen=True)
class SensorTopic:
    """A DBC message published as one message type: its topic, frame id, {field: signal} and QoS."""

    topic: str
    msg_type: Any
    frame_id: str
    fields: dict[str, str]
    steered_by: bool = True  # a GNC step uses it: reliable (SENSOR_STREAM_QOS), else best effort (SENSOR_QOS)


SENSOR_TOPICS = {
    "Heading": SensorTopic("/atlantis/heading", Heading, "base_link", {"yaw_rad": "yaw_rad", "yaw_rate_rad_s": "yaw_rate_rad_s"}),
    "RudderAngle": SensorTopic("/atlantis/rudder/angle", RudderAngle, "rudder", {"angle_rad": "angle_rad"}),
    "HullSpeed": SensorTopic("/atlantis/water_speed", WaterSpeed, "base_link", {"speed_mps": "speed_mps"}),
    "ApparentWind": SensorTopic("/atlantis/wind/apparent", ApparentWind, "masthead",
                                {"speed_mps": "speed_mps", "angle_rad": "angle_rad"}, steered_by=False),
    "WingTail": SensorTopic("/atlantis/wing/tail", WingTail, "wing", {"tail_angle_rad": "tail_angle_rad"}, steered_by=False),
}
"""The sensor frames that map one to one onto our messages (GPS has its own handlers)."""

_HEARTBEAT_PREFIX = "Heartbeat_"
_SELF_MODULE = "GNC"
_BUS_TIME = "BusTime"
_GIL_SWITCH_INTERVAL_S = 0.0005
_CLOCK_MODULE = "CLOCK"
STAMP_SOURCES = ("auto", "receive_time", "bus_time")


class CanBridgeNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__("can_bridge", **node_options)
        p = declare_parameters(self, PARAMETERS)
        self.p = p
        self.codec = CanCodec(p["dbc_file"] or None)
        self.bus_config = BusConfig(p["interface"], p["channel"], p["bitrate"])
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        if p["stamp_source"] not in STAMP_SOURCES:
            raise ValueError(f"parameter stamp_source must be one of {', '.join(STAMP_SOURCES)}; found {p['stamp_source']!r}")
        self.bus_time_stamps = p["stamp_source"] == "bus_time" or (p["stamp_source"] == "auto" and self.use_sim_time)
        self.bus_time_ns: int | None = None
        self.bus_stamp: Time | None = None  # the stamp of the frames since the last BusTime frame
        self.bus_time_id = self.codec.frame_id(_BUS_TIME) if _BUS_TIME in self.codec.message_names else -1
        self.frames_before_bus_time = 0
        self.pending_fix: tuple[DecodedFrame, Time] | None = None
        self.gps_epoch_ns = round(0.5 * self.codec.cycle_time_s("GPS_Position") * 1e9)  # same epoch: within half a cycle
        low, high = self.codec.signal_range("RudderCommand", "rudder_rate_rad_s")
        self.gate = RudderCommandGate(min(-low, high), p["command_timeout_s"], p["command_max_age_s"])
        self.lock = threading.Lock()  # the bus handle
        self.stats_lock = threading.Lock()  # the monitors, shared with the diagnostics timer
        self.bus: can.BusABC | None = None
        self.backoff = ReconnectBackoff(p["reconnect_initial_s"], p["reconnect_max_s"])
        self.bus_monitor = BusMonitor()
        self.modules = self._module_monitors()
        self.sender_of = {self.codec.frame_id(name): self.codec.sender(name) for name in self.codec.message_names}
        self.command_counter = 0
        self.heartbeat_counter = 0
        self.sent_frames = 0
        self.rejected_reported = 0
        self.receive_buffer_bytes: int | None = None
        self.send_failures = 0

        self.fix_pub = self.create_publisher(NavSatFix, "/atlantis/gps/fix", SENSOR_STREAM_QOS)
        self.velocity_pub = self.create_publisher(TwistStamped, "/atlantis/gps/velocity", SENSOR_STREAM_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        self.handlers: dict[str, Callable[[DecodedFrame, Time], None]] = {
            "GPS_Position": self.on_gps_position, "GPS_Velocity": self.on_gps_velocity,
            **{name: self.publisher_for(spec) for name, spec in SENSOR_TOPICS.items()},
        }
        self.create_subscription(RudderCommand, "/atlantis/rudder/command", self.on_command, COMMAND_QOS)
        self.create_timer(self.codec.cycle_time_s(RUDDER_COMMAND), self.on_command_watchdog)
        self.create_timer(self.codec.cycle_time_s(f"{_HEARTBEAT_PREFIX}{_SELF_MODULE}"), self.on_heartbeat)
        self.create_timer(p["diagnostics_period_s"], self.on_diagnostics)

        self.stopping = threading.Event()
        # Two Python threads share the GIL: with the default 5 ms switch interval a command waits up to that long
        # behind a burst of frames; at 0.5 ms the executor thread gets it within a frame or two.
        sys.setswitchinterval(_GIL_SWITCH_INTERVAL_S)
        self.receiver = threading.Thread(target=self.receive_loop, name="can_receive", daemon=True)
        self.receiver.start()
        self.get_logger().info(f"CAN bridge on {self.bus_config.describe()} with {self.codec.path.name}")

    def _module_monitors(self) -> dict[str, ModuleMonitor]:
        """A monitor per sending module but ours, from the DBC's cycle times."""
        rate: dict[str, float] = {}
        fastest: dict[str, float] = {}
        for name in self.codec.message_names:
            sender, cycle = self.codec.sender(name), self.codec.cycle_time_s(name)
            if sender == _SELF_MODULE or (sender == _CLOCK_MODULE and not self.bus_time_stamps):
                continue
            rate[sender] = rate.get(sender, 0.0) + (1.0 / cycle if math.isfinite(cycle) else 0.0)
            if not name.startswith(_HEARTBEAT_PREFIX):
                fastest[sender] = min(fastest.get(sender, math.inf), cycle)
        self.data_modules = set(fastest)
        return {
            name: ModuleMonitor(name, rate[name], STALE_CYCLES * fastest[name] if name in fastest
                                else STALE_CYCLES * self.codec.cycle_time_s(f"{_HEARTBEAT_PREFIX}{name}"))
            for name in sorted(rate)
        }

    # --- the bus -----------------------------------------------------------

    def now_s(self) -> float:
        """The bridge's time: the bus time when frames are stamped with it (the simulator's clock, exact in
        lockstep), else this node's clock."""
        if self.bus_time_stamps and self.bus_time_ns is not None:
            return self.bus_time_ns / 1e9
        return self.get_clock().now().nanoseconds / 1e9

    def clock_started(self) -> bool:
        """False before the first bus time (bus-time stamps) or the first /clock (other sim-time runs)."""
        if self.bus_time_stamps:
            return self.bus_time_ns is not None
        return not self.use_sim_time or self.get_clock().now().nanoseconds > 0

    def ensure_bus(self) -> can.BusABC | None:
        with self.lock:
            if self.bus is not None:
                return self.bus
            if not self.backoff.due(time.monotonic()):
                return None
            try:
                self.bus = self.bus_config.open()
                self.receive_buffer_bytes = enlarge_receive_buffer(self.bus, self.p["receive_buffer_bytes"])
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
        """The frame's receive timestamp on this node's clock (system time, as ROS time is off sim time)."""
        if not msg.timestamp:
            return now
        return Time(nanoseconds=round(msg.timestamp * 1e9), clock_type=now.clock_type)

    def handle_frame(self, msg: can.Message) -> None:
        """Decode one frame and publish it; count and drop what is bad."""
        stamp: Time | None
        if self.bus_time_stamps:  # the bus time of the last BusTime frame; None before the first
            if (msg.arbitration_id == self.bus_time_id and not msg.is_error_frame and not msg.is_extended_id
                    and not msg.is_remote_frame):
                self.take_bus_time(msg)
            stamp = self.bus_stamp
        else:
            stamp = self.frame_stamp(msg, self.get_clock().now())  # one clock read per frame: monitors and stamp
        if stamp is None:
            self.frames_before_bus_time += 1
            return
        with self.stats_lock:
            frame = self.account(msg, stamp.nanoseconds / 1e9)
        if frame is not None:
            handler = self.handlers.get(frame.name)
            if handler is not None:
                handler(frame, stamp)

    def take_bus_time(self, msg: can.Message) -> None:
        try:
            time_ms = self.codec.decode(msg.arbitration_id, bytes(msg.data)).signals["time_ms"]
        except (FrameLengthError, SignalRangeError):
            return  # counted as the CLOCK module's decode error by account()
        self.bus_time_ns = int(time_ms) * 1_000_000
        self.bus_stamp = Time(nanoseconds=self.bus_time_ns, clock_type=self.get_clock().clock_type)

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
        return None if frame.name == _BUS_TIME else frame

    # --- frames -> topics --------------------------------------------------

    def on_gps_position(self, frame: DecodedFrame, stamp: Time) -> None:
        """Hold the position until its epoch's GPS_Velocity frame brings the fix status."""
        if self.pending_fix is not None:
            self.publish_fix(*self.pending_fix, NavSatStatus.STATUS_NO_FIX)  # its velocity frame never came
        self.pending_fix = (frame, stamp)

    def publish_fix(self, frame: DecodedFrame, stamp: Time, status: int) -> None:
        fix = NavSatFix()
        fix.header.stamp, fix.header.frame_id = stamp.to_msg(), "gps"
        fix.status.status, fix.status.service = status, NavSatStatus.SERVICE_GPS
        fix.latitude, fix.longitude = frame.signals["latitude_deg"], frame.signals["longitude_deg"]
        fix.altitude = math.nan
        var = self.p["gps_position_std_m"] ** 2
        fix.position_covariance = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4 * var]
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_APPROXIMATED
        self.fix_pub.publish(fix)

    def on_gps_velocity(self, frame: DecodedFrame, stamp: Time) -> None:
        if self.pending_fix is not None:
            position, position_stamp = self.pending_fix
            self.pending_fix = None
            same_epoch = abs(stamp.nanoseconds - position_stamp.nanoseconds) <= self.gps_epoch_ns
            status = GPS_FIX_STATUS.get(int(frame.signals["fix_status"]), NavSatStatus.STATUS_NO_FIX)
            self.publish_fix(position, position_stamp, status if same_epoch else NavSatStatus.STATUS_NO_FIX)
        msg = TwistStamped()
        msg.header.stamp, msg.header.frame_id = stamp.to_msg(), "enu"
        msg.twist.linear.x, msg.twist.linear.y = frame.signals["velocity_east_mps"], frame.signals["velocity_north_mps"]
        self.velocity_pub.publish(msg)

    def publisher_for(self, spec: SensorTopic) -> Callable[[DecodedFrame, Time], None]:
        """Handler of a frame whose signals map one to one onto a message's fields."""
        publisher = self.create_publisher(spec.msg_type, spec.topic, SENSOR_STREAM_QOS if spec.steered_by else SENSOR_QOS)

        def publish(frame: DecodedFrame, stamp: Time) -> None:
            msg = spec.msg_type(**{field: frame.signals[signal] for field, signal in spec.fields.items()})
            msg.header.stamp, msg.header.frame_id = stamp.to_msg(), spec.frame_id
            publisher.publish(msg)

        return publish

    # --- commands -> frames ------------------------------------------------

    def on_command(self, msg: RudderCommand) -> None:
        if not self.clock_started():
            self.gate.rejected["clock_not_started"] += 1
            return
        now_s = self.now_s()
        decision = self.gate.command(msg.rudder_rate_rad_s, msg.mode, stamp_to_ns(msg.header.stamp) / 1e9, now_s)
        if decision is None:
            self.get_logger().warning(
                f"rudder command refused ({msg.rudder_rate_rad_s!r} rad/s, mode {msg.mode}): {dict(self.gate.rejected)}",
                throttle_duration_sec=1.0,
            )
            return
        self.send_command(decision, stamp_to_ns(msg.header.stamp))

    def on_command_watchdog(self) -> None:
        if not self.clock_started():
            return
        now_s = self.now_s()
        if self.gate.expired(now_s):
            decision = self.gate.safe(now_s)
            self.get_logger().warning(f"sending the safe command (hold): {decision.reason}", throttle_duration_sec=5.0)
            self.send_command(decision, round(now_s * 1e9))

    def send_command(self, decision: GateDecision, measurement_stamp_ns: int) -> None:
        self.command_counter = (self.command_counter + 1) % 256
        self.send_frame(RUDDER_COMMAND, *rudder_command_frame(
            self.codec, rudder_rate_rad_s=decision.rudder_rate_rad_s, mode=int(decision.mode),
            counter=self.command_counter, measurement_stamp_ns=measurement_stamp_ns))

    def on_heartbeat(self) -> None:
        self.heartbeat_counter = (self.heartbeat_counter + 1) % 256
        self.send(f"{_HEARTBEAT_PREFIX}{_SELF_MODULE}", {"counter": self.heartbeat_counter, "status": 0})

    def send(self, name: str, values: dict[str, float]) -> None:
        self.send_frame(name, *self.codec.encode(name, values))

    def send_frame(self, name: str, frame_id: int, data: bytes) -> None:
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
            stamps="bus_time" if self.bus_time_stamps else "receive_time", receive_buffer_bytes=self.receive_buffer_bytes,
            frames_before_bus_time=self.frames_before_bus_time,
        ))
        g = self.gate
        safe = g.last is not None and g.last.safe
        rejected = sum(g.rejected.values())
        level = Level.WARN if safe or rejected > self.rejected_reported else Level.OK
        self.rejected_reported = rejected
        message = f"SAFE COMMAND (hold): {g.last.reason}" if (safe and g.last) else "commands flowing"
        array.status.append(_status(
            "can_bridge: rudder command", level, message, "can:RUDDER_ACTUATOR",
            safe_hold=safe, safe_sent=g.safe_sent, clamped=g.clamped,
            last_valid_age_s=f"{now_s - g.last_valid_s:.3f}", **{f"rejected_{k}": v for k, v in g.rejected.items()},
        ))
        self.diagnostics_pub.publish(array)

    def on_shutdown(self) -> None:
        now_s = self.now_s()
        self.send_command(self.gate.safe(now_s), round(now_s * 1e9))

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
