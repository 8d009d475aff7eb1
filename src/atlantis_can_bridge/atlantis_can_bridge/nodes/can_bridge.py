"""can_bridge: the only node that touches the CAN bus.

Publishes   gps/fix (sensor_msgs/NavSatFix), once its epoch's GPS_Velocity
            frame (the fix status) has come (`core.gps_fix`), gps/velocity
            (geometry_msgs/TwistStamped, ENU), heading, rudder/angle,
            water_speed, wind/apparent, wing/tail (atlantis_msgs), each stamped
            with its frame's time (`stamp_source`: `core.bridge_clock`);
            /diagnostics: modules, bus link, rudder and wing gates
            (`core.diagnostics`)
Subscribes  rudder/command, wing/command: checked and sent as the DBC's
            RudderCommand and WingCommand frames; the command deadline
            (MODE_SAFE at the centring rate), the feather deadline and the
            wing's cycle as `core.bridge_step.BridgeStep` decides
Namespace   the names above but /clock and /diagnostics (global, as ROS has them)
            are relative: in the boat's namespace, /atlantis by default
            (`-r __ns:=/boat1` moves them; atlantis_ros.names)

Every decision is a core's: the bus session (`core.session.BusSession`, its
threading contract in its docstring) opens and reopens the bus and runs the
receive thread, which gives each frame to `core.intake.FrameIntake` (link,
stamp, accounting) and publishes what comes back; the executor gives each
command and timer event, with one reading of the clocks
(`core.bridge_clock.BridgeTime`), to `core.bridge_step.BridgeStep`, which
sends through `core.transmit.Transmitter` and moves the timers here. This
node declares the parameters (`can_bridge_parameters`), converts messages
(`can_bridge_messages`) and logs what the cores say. A receive thread that
dies (a BaseException) makes it report ERROR and exit non-zero.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from operator import attrgetter
from typing import Any, ClassVar

import can
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.timer import Timer
from sensor_msgs.msg import NavSatFix

from atlantis_can_bridge.core.accounting import HEARTBEAT_PREFIX, SELF_MODULE, FrameAccountant
from atlantis_can_bridge.core.bridge_clock import BridgeTime, StampPolicy, own_stamp_offset_ns, uses_bus_time
from atlantis_can_bridge.core.bridge_step import BridgeStep, BridgeTimer, Outcome, centring_law
from atlantis_can_bridge.core.bus import BusConfig, enlarge_receive_buffer
from atlantis_can_bridge.core.dbc import CanCodec, DecodedFrame
from atlantis_can_bridge.core.diagnostics import bus_report, module_report
from atlantis_can_bridge.core.gps_fix import GpsFix, GpsFixAssembler
from atlantis_can_bridge.core.intake import FrameIntake
from atlantis_can_bridge.core.link import BusLink, LinkConfig
from atlantis_can_bridge.core.rudder_frame import RUDDER_COMMAND
from atlantis_can_bridge.core.session import BusSession, BusWrapper, ReportLevel
from atlantis_can_bridge.core.transmit import Transmitter
from atlantis_can_bridge.core.wing_frame import WING_COMMAND
from atlantis_msgs.msg import RudderAngle, RudderCommand, WingCommand
from atlantis_ros.names import in_boat_namespace
from atlantis_ros.params import ParameterSpec, declare_parameters
from atlantis_ros.qos import COMMAND_QOS, SENSOR_QOS, SENSOR_STREAM_QOS
from atlantis_ros.stamps import stamp_to_ns

from . import can_bridge_messages as messages
from .bridge_process import GIL_SWITCH_INTERVAL_S, bridge_switch_interval, run_bridge
from .can_bridge_messages import GPS_FIX_STATUS, SENSOR_TOPICS, SensorTopic
from .can_bridge_parameters import PARAMETERS

__all__ = ["CanBridgeNode", "BusWrapper", "main", "run_bridge", "bridge_switch_interval", "GIL_SWITCH_INTERVAL_S", "PARAMETERS",
           "GPS_FIX_STATUS", "SENSOR_TOPICS"]

NODE_NAME = "can_bridge"  # renamed by -r __node:=, it still takes its parameter file sections


class _Timers:
    """BridgeStep's TimerPort (core.bridge_step) over the node's rclpy timers."""

    def __init__(self, timers: Mapping[BridgeTimer, Timer]) -> None:
        self.timers = timers

    def reset(self, timer: BridgeTimer, period_ns: int | None = None) -> None:
        if period_ns is not None:
            self.timers[timer].timer_period_ns = period_ns
        self.timers[timer].reset()

    def cancel(self, timer: BridgeTimer, period_ns: int | None = None) -> None:
        self.timers[timer].cancel()
        if period_ns is not None:
            self.timers[timer].timer_period_ns = period_ns


class CanBridgeNode(Node):
    specs: ClassVar[Sequence[ParameterSpec]] = PARAMETERS
    """The parameters this node declares (a test executable adds its own)."""

    def __init__(self, *, on_fatal: Callable[[], None] | None = None, **node_options: Any) -> None:
        """`on_fatal` is called (from the dying thread) when the receive thread dies; main() makes the process
        stop and exit non-zero, a test checks the report."""
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        p = declare_parameters(self, self.specs, check=self.check_parameters, apply=self.apply_parameters,
                               default_name=NODE_NAME)
        self.p, self.on_fatal, self.fatal = p, on_fatal, ""
        self.codec = CanCodec(p["dbc_file"] or None)
        self.bus_config = BusConfig(p["interface"], p["channel"], p["bitrate"])
        self.bus_wrapper = self.make_bus_wrapper(p)
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.bus_time_stamps = uses_bus_time(p["stamp_source"], use_sim_time=self.use_sim_time)
        # same epoch: within half a cycle
        self.gps_fixes = GpsFixAssembler(epoch_ns=round(0.5 * self.codec.cycle_time_s("GPS_Position") * 1e9))
        self.command_cycle_s = self.codec.cycle_time_s(RUDDER_COMMAND)
        self.transmitter = Transmitter(send=lambda name, frame_id, data: self.session.send(
            name, frame_id, data, timeout_s=self.p["send_timeout_s"]),
            on_build_error=lambda exc, where: self.session.handler_failed(exc, where))
        self.policy = StampPolicy(self.bus_time_stamps, self.use_sim_time, own_stamp_offset_ns(self.codec))
        timers: dict[BridgeTimer, Timer] = {}
        self.step = BridgeStep(codec=self.codec, policy=self.policy, command_timeout_s=p["command_timeout_s"],
                               command_max_age_s=p["command_max_age_s"], centring=centring_law(p, self.command_cycle_s),
                               transmitter=self.transmitter, timers=_Timers(timers), report=self.report)
        self.stats_lock = threading.Lock()  # the monitors, shared with the diagnostics timer
        link = BusLink(LinkConfig(p["reconnect_initial_s"], p["reconnect_max_s"], p["healthy_reset_s"],
                                  p["errors_to_reopen"], p["bus_off_reopen_s"]))
        wrapper = self.bus_wrapper
        self.session = BusSession(open_bus=self.open_bus, wrap=wrapper.wrap if wrapper is not None else lambda bus: bus,
                                  link=link, describe=self.bus_config.describe(), receive_timeout_s=p["receive_timeout_s"],
                                  on_frame=self.handle_frame, report=self.report, on_death=self.receive_thread_died)
        self.accountant = FrameAccountant(self.codec, with_clock=self.bus_time_stamps)  # under stats_lock
        self.bus_monitor, self.modules = self.accountant.bus, self.accountant.modules
        self.intake = FrameIntake(codec=self.codec, session=self.session, accountant=self.accountant,
                                  stats_lock=self.stats_lock, bus_time_stamps=self.bus_time_stamps)
        self.receive_buffer_bytes: int | None = None

        self.fix_pub = self.create_publisher(NavSatFix, "gps/fix", SENSOR_STREAM_QOS)
        self.velocity_pub = self.create_publisher(TwistStamped, "gps/velocity", SENSOR_STREAM_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", COMMAND_QOS)
        self.handlers: dict[str, Callable[[DecodedFrame, int], None]] = {
            "GPS_Position": self.on_gps_position, "GPS_Velocity": self.on_gps_velocity,
            **{name: self.publisher_for(spec) for name, spec in SENSOR_TOPICS.items()},
        }
        self.create_subscription(RudderCommand, "rudder/command", self.on_command, COMMAND_QOS)
        self.create_subscription(WingCommand, "wing/command", self.on_wing_command, COMMAND_QOS)
        # Deadlines, not polls: both are re-armed (reset) at each valid command and fire at last + period.
        step = self.step
        timers[BridgeTimer.COMMAND_DEADLINE] = self.create_timer(p["command_timeout_s"],
                                                                 lambda: step.command_deadline(self.now()))
        timers[BridgeTimer.FEATHER_DEADLINE] = self.create_timer(p["command_loss_feather_s"],
                                                                 lambda: step.feather_deadline(self.now()))
        step.arm(self.now())  # the node's clock: 0 on sim time before the first /clock
        timers[BridgeTimer.SAFE_CYCLE] = self.create_timer(self.command_cycle_s, lambda: step.safe_cycle(self.now()))
        timers[BridgeTimer.SAFE_CYCLE].cancel()  # runs only while the bridge sends MODE_SAFE on its own
        timers[BridgeTimer.WING_CYCLE] = self.create_timer(self.codec.cycle_time_s(WING_COMMAND), step.wing_cycle_timer)
        self.create_timer(self.codec.cycle_time_s(f"{HEARTBEAT_PREFIX}{SELF_MODULE}"), step.heartbeat)
        self.create_timer(p["diagnostics_period_s"], self.on_diagnostics)

        self.session.start()
        extra = f" ({self.bus_wrapper.describe()})" if self.bus_wrapper is not None else ""
        self.get_logger().info(f"CAN bridge on {self.bus_config.describe()} with {self.codec.path.name}{extra}")

    def make_bus_wrapper(self, p: Mapping[str, Any]) -> BusWrapper | None:
        """What wraps the bus once it is opened, from the declared parameters `p`: nothing here (the test
        executable can_bridge_fault_rig injects faults this way). Called before the bus is first opened."""
        return None

    # What tests and tools read of the cores.
    gate = property(attrgetter("step.gate"))  # core.command_gate.RudderCommandGate
    wing_gate = property(attrgetter("step.wing_gate"))  # core.wing_gate.WingCommandGate
    rudder_angles = property(attrgetter("step.rudder_angles"))  # core.centring.AngleHistory
    bus_time_ns = property(attrgetter("intake.bus_time_ns"))  # the last BusTime frame's, ns; None before the first
    frames_before_bus_time = property(attrgetter("intake.frames_before_bus_time"))
    bus = property(attrgetter("session.bus"))  # the open bus (a can.BusABC, or its wrapper), or None
    link = property(attrgetter("session.link"))  # core.link.BusLink
    receiver = property(attrgetter("session.thread"))  # the receive thread

    def now(self) -> BridgeTime:
        """One reading of the clocks: this node's and the last bus time."""
        return BridgeTime(self.get_clock().now().nanoseconds, self.intake.bus_time_ns)

    # --- the bus -----------------------------------------------------------

    def open_bus(self) -> Any:
        """The interface opened, with the receive buffer asked for (in the session's lock)."""
        raw = self.bus_config.open()
        self.receive_buffer_bytes = enlarge_receive_buffer(raw, self.p["receive_buffer_bytes"])
        return raw

    def report(self, level: ReportLevel, line: str) -> None:
        """A line of a core, logged at its level (one call site per level: rclpy ties a site to its severity)."""
        log = self.get_logger()
        if level == "debug":
            log.debug(line)
        elif level == "info":
            log.info(line)
        elif level == "warning":
            log.warning(line)
        else:
            log.error(line)

    def receive_thread_died(self, exc: BaseException) -> None:
        self.fatal = f"receive thread died: {type(exc).__name__}: {exc}"
        self.get_logger().fatal(f"{self.fatal}; no sensor data can be published: reporting ERROR and stopping")
        try:
            self.on_diagnostics()
        except Exception as diag_exc:  # noqa: BLE001 (the report is best effort; the exit below is not)
            self.get_logger().error(f"diagnostics after the receive thread died failed: {diag_exc}")
        if self.on_fatal is not None:
            self.on_fatal()

    def handle_frame(self, msg: can.Message) -> None:
        """Decode one frame (core.intake) and publish it."""
        taken = self.intake.take(msg, lambda: self.get_clock().now().nanoseconds)
        if taken is not None:
            handler = self.handlers.get(taken[0].name)
            if handler is not None:
                handler(*taken)

    # --- frames -> topics --------------------------------------------------

    def on_gps_position(self, frame: DecodedFrame, stamp_ns: int) -> None:
        """Hold the position until its epoch's GPS_Velocity frame brings the fix status (core.gps_fix)."""
        held = self.gps_fixes.position(stamp_ns, frame.signals["latitude_deg"], frame.signals["longitude_deg"])
        if held is not None:
            self.publish_fix(held)  # its velocity frame never came: no fix

    def on_gps_velocity(self, frame: DecodedFrame, stamp_ns: int) -> None:
        fix = self.gps_fixes.velocity(stamp_ns, int(frame.signals["fix_status"]))
        if fix is not None:
            self.publish_fix(fix)
        self.velocity_pub.publish(messages.velocity_message(frame, stamp_ns))

    def publish_fix(self, gps: GpsFix) -> None:
        self.fix_pub.publish(messages.fix_message(gps, position_std_m=self.p["gps_position_std_m"]))

    def publisher_for(self, spec: SensorTopic) -> Callable[[DecodedFrame, int], None]:
        """Handler of a frame whose signals map one to one onto a message's fields (published as CDR bytes)."""
        publisher = self.create_publisher(spec.msg_type, spec.topic, SENSOR_STREAM_QOS if spec.steered_by else SENSOR_QOS)
        write, angles = messages.sensor_writer(spec), self.step.rudder_angles if spec.msg_type is RudderAngle else None

        def publish(frame: DecodedFrame, stamp_ns: int) -> None:
            if angles is not None:  # the centring law's input
                angles.add(stamp_ns / 1e9, frame.signals["angle_rad"])
            publisher.publish(write(frame, stamp_ns))

        return publish

    # --- commands -> core.bridge_step ------------------------------------------

    def check_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters, checked as at start (ValueError: refused); nothing changes here."""
        centring_law(p, self.command_cycle_s)

    def apply_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters that passed :meth:`check_parameters`, in force from the next command or fix.

        gps_position_std_m and send_timeout_s are read where they are used."""
        self.step.centring = centring_law(p, self.command_cycle_s)
        self.get_logger().info("parameters set: " + ", ".join(f"{name} = {p[name]!r}" for name in sorted(changed)))

    def on_command(self, msg: RudderCommand) -> None:
        if self.step.rudder_command(msg.rudder_rate_rad_s, msg.mode, stamp_to_ns(msg.header.stamp),
                                    self.now()) is Outcome.REFUSED:
            self.get_logger().warning(
                f"rudder command refused ({msg.rudder_rate_rad_s!r} rad/s, mode {msg.mode}): {dict(self.gate.rejected)}",
                throttle_duration_sec=1.0)

    def on_wing_command(self, msg: WingCommand) -> None:
        if self.step.wing_command(msg.mode, stamp_to_ns(msg.header.stamp), msg.reason, self.now()) is Outcome.REFUSED:
            self.get_logger().warning(f"wing command refused (mode {msg.mode}): {dict(self.wing_gate.rejected)}",
                                      throttle_duration_sec=1.0)

    # --- diagnostics -------------------------------------------------------

    def on_diagnostics(self) -> None:
        now_s = self.policy.now_s(self.now())
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        with self.stats_lock:
            healths, bus_counts = self.accountant.healths(now_s), self.accountant.bus_counts()
        bus = bus_report(
            self.session.link_snapshot(), hardware_id=self.bus_config.describe(), fatal=self.fatal,
            receive_thread_alive=self.receiver.is_alive(), stopping=self.session.stopping.is_set(), bus_counts=bus_counts,
            sent_frames=self.transmitter.sent_total, send_failures=self.transmitter.failed_total,
            stamps="bus_time" if self.bus_time_stamps else "receive_time", receive_buffer_bytes=self.receive_buffer_bytes,
            frames_before_bus_time=self.intake.frames_before_bus_time,
            extra=self.bus_wrapper.values() if self.bus_wrapper is not None else None)
        reports = [*map(module_report, healths), bus, self.step.rudder_report(now_s), self.step.wing_report()]
        array.status = [messages.status_message(r) for r in reports]
        self.diagnostics_pub.publish(array)

    def on_shutdown(self) -> None:
        """The safe commands (core.bridge_step): MODE_SAFE (centring) and a feathered wing."""
        self.step.shutdown(self.now())

    def destroy_node(self) -> None:
        self.session.stop()
        super().destroy_node()  # type: ignore[no-untyped-call]  # rclpy's Node.destroy_node is unannotated


def main(args: list[str] | None = None) -> int:
    """Run the bridge; exit 1 when its receive thread died (the node stops itself, sending its safe commands)."""
    return run_bridge(CanBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
