"""plant_sim: the simulated boat, on sim time, for tests and demos.

Publishes   /clock (rosgraph_msgs/Clock), the sensor topics the CAN bridge
            publishes on the boat (/atlantis/gps/fix, /atlantis/gps/velocity,
            /atlantis/rudder/angle, /atlantis/heading, /atlantis/water_speed),
            /atlantis/sim/true_state (scoring only: no GNC node subscribes to it)
Subscribes  /atlantis/rudder/command

Runs `speed_factor` times faster than the wall clock; its own timers are on
the wall clock (it is the clock source), every stamp it writes is sim time.
The physics is atlantis_sim.core.plant.
"""

from __future__ import annotations

import math
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import NavSatFix, NavSatStatus
from std_msgs.msg import Header

from atlantis_gnc.core.geodesy import LocalTangentPlane
from atlantis_gnc.ros import COMMAND_QOS, SENSOR_QOS, ParameterSpec, declare_parameters, ns_to_stamp, run_node
from atlantis_msgs.msg import Heading, RudderAngle, RudderCommand, TrueState, WaterSpeed
from atlantis_sim.core.plant import CatamaranPlant, PlantParameters, PlantState

__all__ = ["PlantSimNode", "main", "PARAMETERS"]

PARAMETERS = (
    ParameterSpec("speed_factor", 10.0, "sim seconds per wall second", 0.1, 100.0, read_only=True),
    ParameterSpec("wall_tick_s", 0.01, "wall-clock period of the integration timer, s", 0.001, 0.1, read_only=True),
    ParameterSpec("origin_latitude_deg", 36.8, "latitude of the sim ENU origin, deg", -89.0, 89.0, read_only=True),
    ParameterSpec("origin_longitude_deg", -121.8, "longitude of the sim ENU origin, deg", -180.0, 180.0, read_only=True),
    ParameterSpec("initial_east_m", 0.0, "start position east of the origin, m", read_only=True),
    ParameterSpec("initial_north_m", 0.0, "start position north of the origin, m", read_only=True),
    ParameterSpec("initial_yaw_deg", 0.0, "start heading, ENU yaw, deg", -360.0, 360.0, read_only=True),
    ParameterSpec("cruise_speed_mps", 2.0, "speed through the water under the trolling motor, m/s", 0.0, 10.0, read_only=True),
    ParameterSpec("current_east_mps", 0.0, "water current, east component, m/s", -2.0, 2.0, read_only=True),
    ParameterSpec("current_north_mps", 0.0, "water current, north component, m/s", -2.0, 2.0, read_only=True),
    ParameterSpec("gps_error_std_m", 0.36, "slowly varying GPS position error, m (1 sigma)", 0.0, 10.0, read_only=True),
    ParameterSpec("seed", 0, "seed of every random source", 0, 2**31 - 1, read_only=True),
    ParameterSpec("gps_period_s", 0.1, "GPS fix and velocity period, s", 0.01, 1.0, read_only=True),
    ParameterSpec("sensor_period_s", 0.05, "rudder angle, heading, water speed period, s", 0.01, 1.0, read_only=True),
    ParameterSpec("true_state_period_s", 0.1, "true-state period, s", 0.01, 1.0, read_only=True),
    ParameterSpec("command_timeout_s", 0.5, "without a command for this long the rudder holds, s (sim time)", 0.05, 10.0),
)


class PlantSimNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__("plant_sim", **node_options)
        p = declare_parameters(self, PARAMETERS)
        self.p = p
        self.plane = LocalTangentPlane(p["origin_latitude_deg"], p["origin_longitude_deg"])
        self.plant = CatamaranPlant(
            PlantParameters(
                cruise_speed_mps=p["cruise_speed_mps"], current_east_mps=p["current_east_mps"],
                current_north_mps=p["current_north_mps"], gps_slow_error_std_m=p["gps_error_std_m"], seed=p["seed"],
            ),
            PlantState(east_m=p["initial_east_m"], north_m=p["initial_north_m"], yaw_rad=math.radians(p["initial_yaw_deg"]),
                       water_speed_mps=p["cruise_speed_mps"]),
        )
        self.steps_per_tick = max(1, round(p["speed_factor"] * p["wall_tick_s"] / self.plant.params.step_s))
        self.command_rad_s = 0.0
        self.command_time_s = -math.inf
        self.next_gps_s = self.next_sensor_s = self.next_truth_s = 0.0
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", 10)
        self.fix_pub = self.create_publisher(NavSatFix, "/atlantis/gps/fix", SENSOR_QOS)
        self.vel_pub = self.create_publisher(TwistStamped, "/atlantis/gps/velocity", SENSOR_QOS)
        self.rudder_pub = self.create_publisher(RudderAngle, "/atlantis/rudder/angle", SENSOR_QOS)
        self.heading_pub = self.create_publisher(Heading, "/atlantis/heading", SENSOR_QOS)
        self.speed_pub = self.create_publisher(WaterSpeed, "/atlantis/water_speed", SENSOR_QOS)
        self.truth_pub = self.create_publisher(TrueState, "/atlantis/sim/true_state", COMMAND_QOS)
        self.create_subscription(RudderCommand, "/atlantis/rudder/command", self.on_command, COMMAND_QOS)
        self.create_timer(p["wall_tick_s"], self.on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def on_command(self, msg: RudderCommand) -> None:
        if math.isfinite(msg.rudder_rate_rad_s):
            self.command_rad_s = msg.rudder_rate_rad_s
            self.command_time_s = self.plant.state.time_s

    def on_tick(self) -> None:
        for _ in range(self.steps_per_tick):
            fresh = self.plant.state.time_s - self.command_time_s <= self.p["command_timeout_s"]
            state = self.plant.step(self.command_rad_s if fresh else 0.0)
            self.publish_due(state)
        clock = ClockMsg()
        clock.clock = ns_to_stamp(round(self.plant.state.time_s * 1e9))
        self.clock_pub.publish(clock)

    def publish_due(self, state: PlantState) -> None:
        t = state.time_s
        stamp = ns_to_stamp(round(t * 1e9))
        if t + 1e-9 >= self.next_gps_s:
            self.next_gps_s += self.p["gps_period_s"]
            s = self.plant.sensors()
            lat, lon, _ = self.plane.to_geodetic(s.gps_east_m, s.gps_north_m)
            fix = NavSatFix()
            fix.header.stamp, fix.header.frame_id = stamp, "gps"
            fix.status.status, fix.status.service = NavSatStatus.STATUS_GBAS_FIX, NavSatStatus.SERVICE_GPS
            fix.latitude, fix.longitude = lat, lon
            fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_APPROXIMATED
            var = self.p["gps_error_std_m"] ** 2
            fix.position_covariance = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4 * var]
            self.fix_pub.publish(fix)
            vel = TwistStamped()
            vel.header.stamp, vel.header.frame_id = stamp, "enu"
            vel.twist.linear.x, vel.twist.linear.y = s.gps_velocity_east_mps, s.gps_velocity_north_mps
            self.vel_pub.publish(vel)
        if t + 1e-9 >= self.next_sensor_s:
            self.next_sensor_s += self.p["sensor_period_s"]
            s = self.plant.sensors()
            self.rudder_pub.publish(RudderAngle(header=_header(stamp, "rudder"), angle_rad=s.rudder_angle_rad))
            self.heading_pub.publish(Heading(header=_header(stamp, "base_link"), yaw_rad=s.heading_rad))
            self.speed_pub.publish(WaterSpeed(header=_header(stamp, "base_link"), speed_mps=s.water_speed_mps))
        if t + 1e-9 >= self.next_truth_s:
            self.next_truth_s += self.p["true_state_period_s"]
            self.truth_pub.publish(self.true_state(state, stamp))

    def true_state(self, s: PlantState, stamp: Time) -> TrueState:
        lat, lon, _ = self.plane.to_geodetic(s.east_m, s.north_m)
        ve, vn = s.velocity_enu_mps
        ve += self.plant.params.current_east_mps
        vn += self.plant.params.current_north_mps
        return TrueState(
            header=_header(stamp, "enu"), east_m=s.east_m, north_m=s.north_m, latitude_deg=lat, longitude_deg=lon,
            yaw_rad=s.yaw_rad, yaw_rate_rad_s=s.yaw_rate_rad_s, course_rad=math.atan2(vn, ve),
            speed_over_ground_mps=math.hypot(ve, vn), water_speed_mps=s.water_speed_mps, sway_mps=0.0,
            rudder_angle_rad=s.rudder_angle_rad, rudder_rate_rad_s=s.rudder_rate_rad_s, wind_speed_mps=0.0,
        )


def _header(stamp: Time, frame_id: str) -> Header:
    return Header(stamp=stamp, frame_id=frame_id)


def main(args: list[str] | None = None) -> int:
    return run_node(PlantSimNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
