"""plant_sim: the simulated boat and its CAN modules, on sim time, for tests and demos.

CAN bus    sends each module's frames through the DBC at their cycle times
           (BusTime first in each 10 ms step, then GPS, heading, rudder angle
           sensor, hull speed, anemometer, wing tail) and each module's 1 Hz
           heartbeat with its rolling counter and status (0 ok, 1 acting on
           its own contract, 2 refused a command frame in the last
           `module_refusal_window_s`); plays the rudder actuator
           (atlantis_sim.core.actuator: the DBC's contract, checksum and
           counter checked, a modelled latency, centring on its own angle
           sensor after its timeout) and the wing (atlantis_sim.core.wing:
           WingCommand frames, feathered after 3 s without one).
Publishes  /clock (rosgraph_msgs/Clock): every other node runs on sim time;
           sim/true_state (scoring only: no GNC node subscribes);
           /diagnostics: the lockstep's, the actuator's, the wing's and the
           faults' counts.
Namespace  the names above but /clock and /diagnostics (global, as ROS has them)
           are relative: in the boat's namespace, /atlantis by default
           (`-r __ns:=/boat1` moves them; atlantis_ros.names). A second
           simulated boat needs its own clock too (`-r /clock:=/boat1/clock`
           on each of its nodes, atlantis_ros.names.boat_sim_remaps): a
           simulator that finds another publisher of its clock topic exits
           with an error naming it and the remaps

Lockstep (the default, `lockstep: true`): sim time advances as fast as the
machine allows, but never past the moment a GNC step's command must act:
after each fix that paces a GNC step (atlantis_gnc.core.navigation.pacing, the rule
line_guidance applies) the plant integrates on until ``fix time +
command_latency_s`` and then waits until the RudderCommand frame that answers
that fix (its `stamp_ms`) has reached the actuator, which applies it at
exactly that time. So the run is the same whatever the machine's load (as in
ArduPilot/PX4 SITL and Gazebo's lockstep). While it waits, the step's frames
go out again every `lockstep_resend_s` (a message lost on the way is made
good; the nodes answer a repeat with the same message); a command that has
not come after `lockstep_timeout_s` of wall time is given up on, counted and
logged.
Free-running (`lockstep: false`): `speed_factor` times the wall clock, for
runs against the wall clock (speed_factor 1). Every level of the plant
(atlantis_sim.core.plant.PlantParameters) is a parameter `plant.<name>`.
A plant variation (atlantis_sim.core.envelope, `plant_variation_file`: a path,
or the name of a preset of share/atlantis_sim/params/plants; empty: the
nominal plant) applies its `plant` fields on top of those, its features
(rudder effectiveness, stall, misalignment, yaw lag, rudder sway, leeway, a
varying current) to the integration, and its command latency, when it gives
one, in place of `command_latency_s`.

The decisions (the frame schedule and contents, the fault windows, the
commands matched to steps by stamp, the resends and timeouts, the tick's
state machine, the wing's step boundaries, GPS-silent deadline steps) are
atlantis_sim.core.bus_plant.BusPlant over atlantis_sim.core.lockstep.Lockstep,
whose docstrings state the contract; this node declares the parameters
(plant_sim_parameters), owns the bus, the publishers and the wall timer, and
converts between frames and messages and the core's records.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import can
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Header

from atlantis_can_bridge.core.bus import BusConfig, enlarge_receive_buffer
from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.rudder_frame import RudderCommandReceiver
from atlantis_gnc.core.navigation import LocalTangentPlane
from atlantis_msgs.msg import TrueState
from atlantis_ros.names import boat_sim_remaps, in_boat_namespace
from atlantis_ros.params import declare_parameters
from atlantis_ros.qos import LOSSLESS_QOS
from atlantis_ros.spin import NodeRefusal, run_node
from atlantis_ros.stamps import ns_to_stamp
from atlantis_sim.core.actuator import RudderActuator
from atlantis_sim.core.bus_plant import (
    SIM_MODULES,
    BusPlant,
    CanFrame,
    DiagnosticsReport,
    GivenUp,
    TrueStateRecord,
    start_now,
)
from atlantis_sim.core.envelope import EnvelopePlant
from atlantis_sim.core.lockstep import AwaitedStep, LockstepStats
from atlantis_sim.core.plant import CatamaranPlant
from atlantis_sim.core.wing import WingCommandReceiver, WingModule
from atlantis_sim.nodes.plant_sim_parameters import (
    PARAMETERS,
    bus_plant_settings,
    declare_fault_lists,
    plant_levels,
    plant_parameter_specs,
    topic_count,
)

__all__ = ["PlantSimNode", "main", "PARAMETERS", "SIM_MODULES", "plant_parameter_specs", "CanBusAdapter"]

NODE_NAME = "plant_sim"  # renamed by -r __node:=, it still takes its parameter file sections

DIAGNOSTICS_NAME = "plant_sim: lockstep"
"""The simulator's /diagnostics status (harness.run_monitor reads it)."""
_RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024
CLOCK_CHECK_PERIOD_S = 1.0
"""How often (wall) the simulator looks for another publisher of its clock topic, s."""


class CanBusAdapter:
    """A python-can bus as the core's FrameBus: core frames to can.Message and back."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus

    def send(self, frame: CanFrame) -> None:
        self.bus.send(can.Message(arbitration_id=frame.frame_id, data=frame.data, is_error_frame=frame.is_error_frame,
                                  is_extended_id=False))

    def recv(self, timeout_s: float) -> CanFrame | None:
        msg = self.bus.recv(timeout=timeout_s)
        if msg is None:
            return None
        return CanFrame(msg.arbitration_id, bytes(msg.data), msg.is_error_frame, msg.is_remote_frame)


def true_state_msg(r: TrueStateRecord) -> TrueState:
    return TrueState(
        header=Header(stamp=ns_to_stamp(r.stamp_ns), frame_id="enu"), east_m=r.east_m, north_m=r.north_m,
        latitude_deg=r.latitude_deg, longitude_deg=r.longitude_deg, yaw_rad=r.yaw_rad, yaw_rate_rad_s=r.yaw_rate_rad_s,
        course_rad=r.course_rad, speed_over_ground_mps=r.speed_over_ground_mps, water_speed_mps=r.water_speed_mps,
        sway_mps=r.sway_mps, rudder_angle_rad=r.rudder_angle_rad, rudder_rate_rad_s=r.rudder_rate_rad_s,
        wind_speed_mps=r.wind_speed_mps,
    )


def diagnostics_msg(report: DiagnosticsReport) -> DiagnosticArray:
    status = DiagnosticStatus(name=DIAGNOSTICS_NAME, level=bytes([report.level]), hardware_id="sim",
                              message=report.message)
    status.values = [KeyValue(key=k, value=v) for k, v in report.values]
    array = DiagnosticArray()
    array.header.stamp = ns_to_stamp(report.stamp_ns)
    array.status = [status]
    return array


class PlantSimNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        # every one read-only, with its reason
        p = declare_parameters(self, PARAMETERS + plant_parameter_specs(), default_name=NODE_NAME)
        self.p = p
        self.faults = declare_fault_lists(self)
        params, variation = plant_levels(p)
        if variation is not None and variation.variation.command_latency_s is not None:
            p["command_latency_s"] = variation.variation.command_latency_s  # the variation's latency, in place of ours
        settings = bus_plant_settings(p)
        self.plane = LocalTangentPlane(p["origin_latitude_deg"], p["origin_longitude_deg"])
        # the actuator below models the latency: the plant applies each rate at once
        self.plant = CatamaranPlant(params) if variation is None else EnvelopePlant(params, variation.variation)
        self.plant.state = dataclasses.replace(
            self.plant.state, east_m=p["initial_east_m"], north_m=p["initial_north_m"],
            yaw_rad=math.radians(p["initial_yaw_deg"]),
        )
        self.codec = CanCodec(p["dbc_file"] or None)
        self.bus = BusConfig(p["interface"], p["channel"]).open()
        enlarge_receive_buffer(self.bus, _RECEIVE_BUFFER_BYTES)  # its own frames wait there while it integrates
        self.receiver = RudderCommandReceiver(self.codec)
        self.actuator = RudderActuator(
            p["command_latency_s"], p["command_timeout_s"],
            centring_time_constant_s=p["actuator_centring_time_constant_s"],
            centring_rate_max_rad_s=p["actuator_centring_rate_max_rad_s"], refusal_window_s=p["module_refusal_window_s"])
        self.wing_receiver = WingCommandReceiver(self.codec)
        self.wing = WingModule(p["wing_command_timeout_s"], p["wing_first_frame_grace_s"], p["module_refusal_window_s"])
        self.sim = BusPlant(settings=settings, plant=self.plant, codec=self.codec, faults=self.faults, plane=self.plane,
                            actuator=self.actuator, receiver=self.receiver, wing=self.wing,
                            wing_receiver=self.wing_receiver, bus=CanBusAdapter(self.bus), outputs=self,
                            wall_clock_s=time.monotonic)
        self.lockstep = settings.lockstep
        self.created_s = time.monotonic()
        self.wired = [topic_count(item) for item in p["start_after_subscribers"] or () if item]
        self.announced = [topic_count(item) for item in p["start_after_publishers"] or () if item]
        self.started = False
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", 10)
        self.truth_pub = self.create_publisher(TrueState, "sim/true_state", LOSSLESS_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", LOSSLESS_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["wall_tick_s"], self.on_tick, clock=steady)
        self.create_timer(CLOCK_CHECK_PERIOD_S, self.check_one_clock, clock=steady)
        pace = "lockstep" if self.lockstep else f"free-running at {p['speed_factor']:g}x"
        if variation is not None:
            self.get_logger().info(f"plant variation {variation.name!r} ({p['plant_variation_file']}): "
                                   f"{variation.description or 'no description'}; command latency {p['command_latency_s']:g} s")
        self.get_logger().info(f"{params.propulsion.value}, seed {params.seed}, on CAN {p['interface']}:{p['channel']}, {pace}")

    # --- the core's state, for inspection ---------------------------------

    @property
    def time_s(self) -> float:
        return self.plant.state.time_s

    @property
    def stats(self) -> LockstepStats:
        return self.sim.stats

    @property
    def fault_counts(self) -> dict[str, int]:
        return self.sim.fault_counts

    @property
    def awaiting(self) -> tuple[AwaitedStep, ...]:
        return tuple(self.sim.protocol.awaiting)

    def blocking_fix(self) -> AwaitedStep | None:
        """The oldest awaited GNC step whose command must act before the next integration step."""
        return self.sim.blocking_step()

    # --- the core's outputs (PlantOutputs) --------------------------------

    def publish_clock(self, time_ns: int) -> None:
        clock = ClockMsg()
        clock.clock = ns_to_stamp(time_ns)
        self.clock_pub.publish(clock)

    def publish_truth(self, truth: TrueStateRecord) -> None:
        self.truth_pub.publish(true_state_msg(truth))

    def publish_diagnostics(self, report: DiagnosticsReport) -> None:
        self.diagnostics_pub.publish(diagnostics_msg(report))

    def step_given_up(self, given_up: GivenUp) -> None:
        self.get_logger().warning(
            f"lockstep: no command for the fix at {given_up.answer_s:.2f} s after {given_up.limit_s} s "
            f"(wall); going on without it ({given_up.timeouts} so far)")

    # --- the wall timer ---------------------------------------------------

    def ready(self) -> bool:
        """True once the nodes that run on sim time are listening (or the wait timed out)."""
        if self.started:
            return True
        waited = time.monotonic() - self.created_s
        missing = self.missing_listeners()
        if start_now(missing, waited_s=waited, start_timeout_s=self.p["start_timeout_s"]):
            self.started = True
            if missing:
                self.get_logger().warning(f"starting after {waited:.1f} s without: {'; '.join(missing)} "
                                          "(start_timeout_s reached)")
            else:
                self.get_logger().info(f"starting after {waited:.1f} s with {self.clock_pub.get_subscription_count()} "
                                       "/clock subscribers")
            self.sim.start()
        return self.started

    def missing_listeners(self) -> list[str]:
        """What the start still waits for: each 'topic: have/want' not yet in the graph."""
        wants = [("/clock subscribers", self.clock_pub.get_subscription_count(), self.p["start_after_clock_subscribers"]),
                 ("true-state subscribers", self.truth_pub.get_subscription_count(),
                  self.p["start_after_truth_subscribers"])]
        wants += [(f"{topic} subscribers", self.count_subscribers(topic), count) for topic, count in self.wired]
        wants += [(f"{topic} publishers", self.count_publishers(topic), count) for topic, count in self.announced]
        return [f"{what} {have}/{want}" for what, have, want in wants if have < want]

    def check_one_clock(self) -> None:
        """Refuse to go on (:class:`NodeRefusal`) while another node publishes this simulator's clock topic."""
        topic = self.clock_pub.topic_name
        others = [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in self.get_publishers_info_by_topic(topic)
                  if (i.node_name, i.node_namespace) != (self.get_name(), self.get_namespace())]
        if others:
            remaps = " ".join(f"-r {r}" for r in boat_sim_remaps("boat2"))
            raise NodeRefusal(self.get_name(), f"{', '.join(others)} also publishes {topic}: two simulators on one "
                              "clock make every node's time jump between them. Give each simulated boat its own: "
                              f"start every node of the second boat with -r __ns:=/boat2 {remaps}")

    def on_tick(self) -> None:
        if self.ready():
            self.sim.tick()

    def on_shutdown(self) -> None:
        self.sim.publish_diagnostics()

    def destroy_node(self) -> None:
        self.bus.shutdown()
        super().destroy_node()  # type: ignore[no-untyped-call]  # rclpy's Node.destroy_node is unannotated


def main(args: list[str] | None = None) -> int:
    return run_node(PlantSimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
