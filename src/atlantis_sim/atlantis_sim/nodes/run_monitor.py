"""RunMonitor: an in-process node that watches a closed-loop run for scoring.

It collects the measured track error (STE) and the simulator's true state
(TSE, through the active line's geometry), and the latest sim time. A line
is scored `settle_s` after tracking on it starts; an invalid sample (stale
GPS, say) is not scored, and only a gap longer than `max_gap_s` restarts the
settling. Used by the demo and the end-to-end tests; not a GNC node.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from rclpy.context import Context
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from atlantis_gnc.core.guidance import GeoLine
from atlantis_gnc.ros import COMMAND_QOS, stamp_to_ns
from atlantis_msgs.msg import ControllerState, RudderCommand, TrackError, TrueState

__all__ = ["RunMonitor", "RunSamples"]


@dataclass
class RunSamples:
    time_s: list[float] = field(default_factory=list)
    all_time_s: list[float] = field(default_factory=list)
    all_cross_track_m: list[float] = field(default_factory=list)
    cross_track_m: list[float] = field(default_factory=list)
    true_time_s: list[float] = field(default_factory=list)
    true_cross_track_m: list[float] = field(default_factory=list)
    true_east_m: list[float] = field(default_factory=list)
    true_all_time_s: list[float] = field(default_factory=list)
    true_speed_mps: list[float] = field(default_factory=list)
    true_wind_mps: list[float] = field(default_factory=list)
    true_north_m: list[float] = field(default_factory=list)
    commands_rad_s: list[float] = field(default_factory=list)
    command_modes: list[int] = field(default_factory=list)
    controller_status: list[int] = field(default_factory=list)


class RunMonitor(Node):
    def __init__(self, lines: list[GeoLine], *, settle_s: float, max_gap_s: float = 2.0,
                 context: Context | None = None) -> None:
        super().__init__("run_monitor", context=context)
        self.lines = {line.line_id: line for line in lines}
        self.settle_s = settle_s
        self.samples = RunSamples()
        self.sim_time_s = 0.0
        self.active_line: int | None = None
        self.tracking_since_s: float | None = None
        self.seen_tracking = False
        self.max_gap_s = max_gap_s  # a longer run of invalid samples restarts the settling
        self.last_tracking_s = -float("inf")
        self.first_clock: tuple[float, float] | None = None  # (wall monotonic s, sim s) of the first /clock
        self.mission_done = False
        self.create_subscription(Clock, "/clock", self.on_clock, 10)
        self.create_subscription(TrackError, "/atlantis/track_error", self.on_track_error, COMMAND_QOS)
        self.create_subscription(TrueState, "/atlantis/sim/true_state", self.on_true_state, COMMAND_QOS)
        self.create_subscription(RudderCommand, "/atlantis/rudder/command", self.on_command, COMMAND_QOS)
        self.create_subscription(ControllerState, "/atlantis/controller/state", self.on_state, COMMAND_QOS)

    def on_clock(self, msg: Clock) -> None:
        self.sim_time_s = stamp_to_ns(msg.clock) / 1e9
        if self.first_clock is None:
            self.first_clock = (time.monotonic(), self.sim_time_s)

    def scoring(self, t: float) -> bool:
        return self.tracking_since_s is not None and t - self.tracking_since_s >= self.settle_s

    def on_track_error(self, msg: TrackError) -> None:
        t = stamp_to_ns(msg.header.stamp) / 1e9
        tracking = msg.valid and msg.phase == TrackError.PHASE_TRACKING
        self.seen_tracking |= tracking
        self.mission_done |= self.seen_tracking and msg.phase == TrackError.PHASE_DONE
        self.samples.all_time_s.append(t)
        self.samples.all_cross_track_m.append(msg.cross_track_m if msg.valid else float("nan"))
        if not tracking:
            if msg.phase != TrackError.PHASE_TRACKING or t - self.last_tracking_s > self.max_gap_s:
                self.tracking_since_s = self.active_line = None
            return
        if msg.line_id != self.active_line or t - self.last_tracking_s > self.max_gap_s:
            self.tracking_since_s, self.active_line = t, msg.line_id
        self.last_tracking_s = t
        if self.scoring(t):
            self.samples.time_s.append(t)
            self.samples.cross_track_m.append(msg.cross_track_m)

    def on_true_state(self, msg: TrueState) -> None:
        t = stamp_to_ns(msg.header.stamp) / 1e9
        self.samples.true_east_m.append(msg.east_m)
        self.samples.true_all_time_s.append(t)
        self.samples.true_speed_mps.append(msg.water_speed_mps)
        self.samples.true_wind_mps.append(msg.wind_speed_mps)
        self.samples.true_north_m.append(msg.north_m)
        line = self.lines.get(self.active_line) if self.active_line is not None else None
        if line is None or not self.scoring(t):
            return
        east, north, _ = line.plane.to_enu(msg.latitude_deg, msg.longitude_deg)
        cross_track, _, _ = line.errors(east, north, msg.course_rad)
        self.samples.true_time_s.append(t)
        self.samples.true_cross_track_m.append(cross_track)

    def on_command(self, msg: RudderCommand) -> None:
        self.samples.commands_rad_s.append(msg.rudder_rate_rad_s)
        self.samples.command_modes.append(msg.mode)

    def on_state(self, msg: ControllerState) -> None:
        self.samples.controller_status.append(msg.status)
