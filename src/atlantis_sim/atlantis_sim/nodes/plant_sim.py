"""plant_sim: the simulated boat and its CAN modules, on sim time, for tests and demos.

CAN bus    sends each sensor module's frames through the DBC at their cycle
           times (GPS, heading, rudder angle sensor, hull speed, anemometer,
           wing tail) and each module's 1 Hz heartbeat with its rolling
           counter; takes RudderCommand frames for the rudder actuator
           (without one for `command_timeout_s` the actuator holds).
Publishes  /clock (rosgraph_msgs/Clock): every other node runs on sim time;
           /atlantis/sim/true_state (scoring only: no GNC node subscribes).

Integrates at 100 Hz, `speed_factor` times faster than the wall clock (it
catches up after a late tick, at most four ticks' worth at once; when the
machine cannot keep up, sim time simply runs slower); its timer is on the
steady clock (it is the clock source). Every level of the
plant (atlantis_sim.core.plant.PlantParameters) is a parameter `plant.<name>`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import can
from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Header

from atlantis_can_bridge.core.bus import BusConfig
from atlantis_can_bridge.core.command_gate import CommandMode
from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.errors import CanBridgeError
from atlantis_gnc.core.geodesy import LocalTangentPlane
from atlantis_gnc.ros import COMMAND_QOS, ParameterSpec, declare_parameters, ns_to_stamp, run_node
from atlantis_msgs.msg import TrueState
from atlantis_sim.core.plant import CatamaranPlant, PlantParameters, PlantState, Propulsion, SensorReadings

__all__ = ["PlantSimNode", "main", "PARAMETERS", "SIM_MODULES"]

SIM_MODULES = ("GPS", "HEADING", "RUDDER_SENSOR", "RUDDER_ACTUATOR", "HULL_SPEED", "ANEMOMETER", "WING")
"""The boat's modules the simulator plays (every one but the GNC computer)."""

PARAMETERS = (
    ParameterSpec("speed_factor", 10.0, "sim seconds per wall second", 0.1, 100.0, read_only=True),
    ParameterSpec("wall_tick_s", 0.005, "wall-clock period of the integration timer, s", 0.001, 0.1, read_only=True),
    ParameterSpec("interface", "virtual", "python-can interface of the simulated bus", read_only=True),
    ParameterSpec("channel", "atlantis", "python-can channel of the simulated bus", read_only=True),
    ParameterSpec("dbc_file", "", "CAN database; empty for the one shipped in atlantis_can_bridge", read_only=True),
    ParameterSpec("origin_latitude_deg", 36.8, "latitude of the sim ENU origin, deg", -89.0, 89.0, read_only=True),
    ParameterSpec("origin_longitude_deg", -121.8, "longitude of the sim ENU origin, deg", -180.0, 180.0, read_only=True),
    ParameterSpec("initial_east_m", 0.0, "start position east of the origin, m", read_only=True),
    ParameterSpec("initial_north_m", 0.0, "start position north of the origin, m", read_only=True),
    ParameterSpec("initial_yaw_deg", 0.0, "start heading, ENU yaw, deg", -360.0, 360.0, read_only=True),
    ParameterSpec("true_state_period_s", 0.1, "true-state period, s (sim time)", 0.01, 1.0, read_only=True),
    ParameterSpec("start_after_clock_subscribers", 0, "wait for this many /clock subscribers before starting", 0, 100, read_only=True),
    ParameterSpec("start_after_truth_subscribers", 0, "and for this many true-state subscribers (a scorer)", 0, 100, read_only=True),
    ParameterSpec("start_timeout_s", 20.0, "start anyway after this long waiting for them, s (wall)", 0.0, 600.0, read_only=True),
    ParameterSpec("command_timeout_s", 0.5, "without a rudder command frame for this long the actuator holds, s (sim)", 0.05, 10.0),
)


def plant_parameter_specs() -> tuple[ParameterSpec, ...]:
    """One read-only parameter `plant.<field>` per level of PlantParameters (SI, radians)."""
    specs = []
    for f in dataclasses.fields(PlantParameters):
        default = getattr(PlantParameters(), f.name)
        if isinstance(default, Propulsion):
            default = default.value
        specs.append(ParameterSpec(f"plant.{f.name}", default, f"plant level {f.name} (SI units, radians)", read_only=True))
    return tuple(specs)


class PlantSimNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__("plant_sim", **node_options)
        p = declare_parameters(self, PARAMETERS + plant_parameter_specs())
        self.p = p
        plant_values = {f.name: p[f"plant.{f.name}"] for f in dataclasses.fields(PlantParameters)}
        try:
            plant_values["propulsion"] = Propulsion(plant_values["propulsion"])
        except ValueError as exc:
            raise ValueError(f"parameter plant.propulsion must be one of {[m.value for m in Propulsion]}; "
                             f"found {plant_values['propulsion']!r}") from exc
        params = PlantParameters(**plant_values)
        self.plane = LocalTangentPlane(p["origin_latitude_deg"], p["origin_longitude_deg"])
        self.plant = CatamaranPlant(params)
        self.plant.state = dataclasses.replace(
            self.plant.state, east_m=p["initial_east_m"], north_m=p["initial_north_m"],
            yaw_rad=math.radians(p["initial_yaw_deg"]),
        )
        self.codec = CanCodec(p["dbc_file"] or None)
        self.bus = BusConfig(p["interface"], p["channel"]).open()
        self.command_id = self.codec.frame_id("RudderCommand")
        self.schedule = {
            name: [0.0, self.codec.cycle_time_s(name)]
            for name in self.codec.message_names if self.codec.sender(name) in SIM_MODULES
        }
        self.heartbeat_counters = dict.fromkeys(SIM_MODULES, 0)
        self.gps_counter = 0
        self.steps_per_tick = max(1, round(p["speed_factor"] * p["wall_tick_s"] / params.step_s))
        self.wall_start: tuple[float, float] | None = None
        self.created_s = time.monotonic()
        self.started = False
        self.command_rad_s = 0.0
        self.command_time_s = -math.inf
        self.bad_command_frames = 0
        self.next_truth_s = 0.0
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", 10)
        self.truth_pub = self.create_publisher(TrueState, "/atlantis/sim/true_state", COMMAND_QOS)
        self.create_timer(p["wall_tick_s"], self.on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"{params.propulsion.value}, seed {params.seed}, on CAN {p['interface']}:{p['channel']}, {p['speed_factor']:g}x"
        )

    def receive_commands(self) -> None:
        """Drain the bus: the rudder actuator takes the latest valid RudderCommand frame."""
        while True:
            msg = self.bus.recv(timeout=0.0)
            if msg is None:
                return
            if msg.arbitration_id != self.command_id or msg.is_error_frame:
                continue
            try:
                signals = self.codec.decode(msg.arbitration_id, bytes(msg.data)).signals
            except CanBridgeError:
                self.bad_command_frames += 1
                continue
            hold = int(signals["mode"]) == CommandMode.HOLD
            self.command_rad_s = 0.0 if hold else signals["rudder_rate_rad_s"]
            self.command_time_s = self.plant.state.time_s

    def steps_due(self) -> int:
        """Steps that keep sim time at `speed_factor` x the wall time since the first tick (at most 4 ticks' worth)."""
        now = time.monotonic()
        if self.wall_start is None:
            self.wall_start = (now, self.plant.state.time_s)
        wall0, sim0 = self.wall_start
        behind_s = sim0 + self.p["speed_factor"] * (now - wall0) - self.plant.state.time_s
        return max(0, min(4 * self.steps_per_tick, math.floor(behind_s / self.plant.params.step_s + 1e-9)))

    def ready(self) -> bool:
        """True once the nodes that run on sim time are listening (or the wait timed out)."""
        if self.started:
            return True
        waited = time.monotonic() - self.created_s
        listening = (self.clock_pub.get_subscription_count() >= self.p["start_after_clock_subscribers"]
                     and self.truth_pub.get_subscription_count() >= self.p["start_after_truth_subscribers"])
        if listening or waited > self.p["start_timeout_s"]:
            self.started = True
            self.get_logger().info(f"starting after {waited:.1f} s with {self.clock_pub.get_subscription_count()} /clock subscribers")
        return self.started

    def on_tick(self) -> None:
        if not self.ready():
            return
        self.receive_commands()
        for _ in range(self.steps_due()):
            fresh = self.plant.state.time_s - self.command_time_s <= self.p["command_timeout_s"]
            state = self.plant.step(self.command_rad_s if fresh else 0.0)
            self.send_due(state.time_s)
            if state.time_s + 1e-9 >= self.next_truth_s:
                self.next_truth_s += self.p["true_state_period_s"]
                self.truth_pub.publish(self.true_state(state, ns_to_stamp(round(state.time_s * 1e9))))
        clock = ClockMsg()
        clock.clock = ns_to_stamp(round(self.plant.state.time_s * 1e9))
        self.clock_pub.publish(clock)

    def send_due(self, t: float) -> None:
        due = [name for name, (next_s, _) in self.schedule.items() if t + 1e-9 >= next_s]
        if not due:
            return
        s = self.plant.sensors()
        for name in due:
            entry = self.schedule[name]
            entry[0] += entry[1]
            frame_id, data = self.codec.encode(name, self.codec.saturate(name, self.frame_values(name, s)))
            self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

    def frame_values(self, name: str, s: SensorReadings) -> dict[str, float]:
        if name.startswith("Heartbeat_"):
            module = name.removeprefix("Heartbeat_")
            self.heartbeat_counters[module] = (self.heartbeat_counters[module] + 1) % 256
            return {"counter": self.heartbeat_counters[module], "status": 0}
        if name == "GPS_Position":
            lat, lon, _ = self.plane.to_geodetic(s.gps_east_m, s.gps_north_m)
            return {"latitude_deg": lat, "longitude_deg": lon}
        if name == "GPS_Velocity":
            self.gps_counter = (self.gps_counter + 1) % 256
            return {"velocity_east_mps": s.gps_velocity_east_mps, "velocity_north_mps": s.gps_velocity_north_mps,
                    "fix_status": 2, "satellites": 9, "counter": self.gps_counter}
        if name == "Heading":
            return {"yaw_rad": s.heading_rad, "yaw_rate_rad_s": s.yaw_rate_rad_s}
        if name == "RudderAngle":
            return {"angle_rad": s.rudder_angle_rad}
        if name == "HullSpeed":
            return {"speed_mps": s.water_speed_mps}
        if name == "ApparentWind":
            return {"speed_mps": s.apparent_wind_speed_mps, "angle_rad": s.apparent_wind_angle_rad}
        if name == "WingTail":
            return {"tail_angle_rad": s.wing_tail_angle_rad}
        raise KeyError(f"plant_sim does not know how to fill {name}")

    def true_state(self, s: PlantState, stamp: Time) -> TrueState:
        lat, lon, _ = self.plane.to_geodetic(s.east_m, s.north_m)
        ve, vn = self.plant.ground_velocity_enu_mps()
        return TrueState(
            header=Header(stamp=stamp, frame_id="enu"), east_m=s.east_m, north_m=s.north_m, latitude_deg=lat,
            longitude_deg=lon, yaw_rad=s.yaw_rad, yaw_rate_rad_s=s.yaw_rate_rad_s, course_rad=math.atan2(vn, ve),
            speed_over_ground_mps=math.hypot(ve, vn), water_speed_mps=s.water_speed_mps, sway_mps=s.sway_mps,
            rudder_angle_rad=s.rudder_angle_rad, rudder_rate_rad_s=s.rudder_rate_rad_s, wind_speed_mps=s.wind_speed_mps,
        )

    def destroy_node(self) -> None:
        self.bus.shutdown()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(PlantSimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
