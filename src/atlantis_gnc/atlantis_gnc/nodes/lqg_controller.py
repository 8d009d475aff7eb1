"""lqg_controller: track error in, rudder-rate command out, one step per track error (5 Hz).

Subscribes  track_error (atlantis_msgs/TrackError)
Publishes   rudder/command (atlantis_msgs/RudderCommand), stamped
            with the track error's stamp (the fix it answers)
            wing/command (atlantis_msgs/WingCommand), with each
            command: TRIM, or FEATHER while the rudder is centred
            controller/state (atlantis_msgs/ControllerState)
Namespace   the names above are relative: in the boat's namespace, /atlantis by
            default (`-r __ns:=/boat1` moves them; atlantis_ros.names)

Every track error gets exactly one command; a duplicate or out-of-order
stamp is refused and counted (the estimator does not step again), and the
track error just answered, received again, gets the same command again. The
per-step logic (holds, failsafe stages, innovation gating, gaps predicted
with the command in force, resets, turns) is
atlantis_gnc.core.control.control_loop.ControlLoop; this node only converts.

Deadline, not a poll: a one-shot timer is armed at each track error for
its stamp + `track_error_timeout_s`; when it fires (no track error since),
the safe command (MODE_SAFE: the bridge centres the rudder at a bounded
rate) and the wing's FEATHER go out at once, then again every GNC period
until a track error comes. The default, 0.33 s, is later than the latest a
live guidance answers (a GNC period plus its `fix_timeout_s` 0.08 s, when a
fix does not come) and earlier than two GNC periods by more than the
command's way to the bus. The timer runs on the node's clock (sim time in
simulation), so a lockstep run, whose clock waits at each step for its
command (at most 0.30 s after the last step's fix, in a GPS-silent window),
never reaches it. A controller file that fails its checks stops the node at
start; on shutdown it sends the safe command.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.node import Node

from atlantis_gnc.core.common import DesignError, ModelFileError
from atlantis_gnc.core.control import (
    ControlDecision,
    ControlInput,
    ControlLoop,
    LoopSettings,
    LoopStatus,
    load_controller,
)
from atlantis_gnc.core.failsafe import Failsafe, WingMode
from atlantis_gnc.core.navigation import Phase
from atlantis_msgs.msg import ControllerState, RudderCommand, TrackError, WingCommand
from atlantis_ros.names import in_boat_namespace
from atlantis_ros.params import ParameterSpec, declare_parameters
from atlantis_ros.qos import COMMAND_QOS, GNC_OUTPUT_QOS
from atlantis_ros.spin import run_node
from atlantis_ros.stamps import ns_to_stamp, stamp_to_ns

__all__ = ["LqgControllerNode", "main", "PARAMETERS"]

_MIN_DELAY_NS = 1_000_000
"""A deadline already past fires this soon, ns (a timer needs a positive period)."""

_LIVE = " (live)"
_FILE = "read-only: the controller file is loaded at start"
_HOLD = "read-only: the heading hold is designed at start"

NODE_NAME = "lqg_controller"  # renamed by -r __node:=, it still takes its parameter file sections

PARAMETERS = (
    ParameterSpec("controller_file", "", f"controller file written by `design` (YAML) ({_FILE})", read_only=True),
    ParameterSpec("stale_after_s", 0.5, "a track error older than this when it arrives is not used (the hold, then the safe "
                  "command), s" + _LIVE, 0.05, 10.0),
    ParameterSpec("track_error_timeout_s", 0.33, "no track error this long after the last one's stamp: the safe command at "
                  "once (a deadline timer); above a GNC period + line_guidance's fix_timeout_s, below two GNC periods, s"
                  + _LIVE, 0.05, 10.0),
    ParameterSpec("cross_track_limit_m", 5.0, "with governor_enabled false, cross-track error beyond this is clipped to it "
                  "before the controller, m" + _LIVE, 0.5, 100.0),
    ParameterSpec("governor_enabled", True, "a reference governor shapes the cross-track the LQR closes (large signals "
                  "within the rate limit); false: the clip of cross_track_limit_m" + _LIVE),
    ParameterSpec("governor_horizon_steps", 60, "GNC periods the governor predicts the loop over" + _LIVE, 2, 500),
    ParameterSpec("governor_rudder_rate_fraction", 1.0, "fraction of the design's rudder-rate limit the governor's "
                  "predicted command keeps" + _LIVE, 0.1, 1.0),
    ParameterSpec("governor_rudder_angle_max_deg", 15.0, "rudder angle the governor's predicted intercept keeps, deg"
                  + _LIVE, 1.0, 25.0),
    ParameterSpec("governor_azimuth_max_deg", 40.0, "largest azimuth error (intercept angle) the governor's prediction "
                  "keeps, deg" + _LIVE, 5.0, 80.0),
    ParameterSpec("turn_rudder_angle_deg", 15.0, "rudder angle held during the open-loop turns between lines, deg" + _LIVE,
                  0.0, 30.0),
    ParameterSpec("max_gap_periods", 3, "GNC periods without a usable measurement the estimator predicts through (the hold) "
                  "before it resets and the safe command goes out" + _LIVE, 0, 50),
    ParameterSpec("actuator_timeout_s", 0.3, "the actuator keeps the last command this long (the DBC's contract), s "
                  "(read-only: the actuator's contract, not a tuning)", 0.05, 10.0, read_only=True),
    ParameterSpec("on_fix_lost", "dead_reckon", "first stage on a dead-reckoned track error: dead_reckon | heading_hold | "
                  "centre" + _LIVE),
    ParameterSpec("dead_reckoning_max_s", 2.0, "LQG on the dead-reckoned cross-track while fix_lost_s <= this, s" + _LIVE,
                  0.0, 3600.0),
    ParameterSpec("heading_hold_max_s", 120.0, "heading hold while fix_lost_s <= this (counted from the fix loss), then the "
                  "rudder centred and the wing feathered, s (at least dead_reckoning_max_s)" + _LIVE, 0.0, 3600.0),
    ParameterSpec("heading_hold_lever_m", 0.0, f"yaw lever L of the heading hold's design, m (0: from the controller's model) "
                  f"({_HOLD})", 0.0, 50.0, read_only=True),
    ParameterSpec("heading_hold_natural_frequency_rad_s", 1.0, f"heading hold's closed-loop natural frequency, rad/s ({_HOLD})",
                  0.05, 5.0, read_only=True),
    ParameterSpec("heading_hold_damping_ratio", 0.7, f"heading hold's closed-loop damping ratio ({_HOLD})", 0.1, 3.0,
                  read_only=True),
    ParameterSpec("heading_hold_rudder_angle_max_deg", 10.0, f"largest rudder angle the heading hold asks for, deg ({_HOLD})",
                  1.0, 25.0, read_only=True),
    ParameterSpec("heading_hold_rudder_time_constant_s", 0.4, "how fast the heading hold's rate command closes on its rudder "
                  f"angle, s (at least one GNC period) ({_HOLD})", 0.2, 5.0, read_only=True),
    ParameterSpec("rudder_trim_time_constant_s", 20.0, "averaging time of the rudder angle on GPS tracking, fed forward by "
                  "the heading hold, s" + _LIVE, 1.0, 600.0),
    ParameterSpec("innovation_gate_cross_track_m", 2.0, "cross-track innovation beyond this is not used (predicted), m" + _LIVE,
                  0.1, 100.0),
    ParameterSpec("innovation_gate_azimuth_deg", 30.0, "azimuth innovation beyond this is not used (predicted), deg" + _LIVE,
                  1.0, 180.0),
    ParameterSpec("innovation_gate_max_consecutive", 5, "gated steps in a row taken as a real change (the estimator reset); "
                  "0 disables the gate" + _LIVE, 0, 100),
)


def control_input(msg: TrackError) -> ControlInput:
    """The message as the core reads it; an unknown phase is an invalid track error (the hold)."""
    known = msg.phase in {int(p) for p in Phase}
    return ControlInput(
        stamp_ns=stamp_to_ns(msg.header.stamp), valid=msg.valid and known, phase=Phase(msg.phase) if known else Phase.TRACKING,
        line_id=int(msg.line_id),
        normalization=int(msg.normalization), cross_track_m=msg.cross_track_m, azimuth_error_rad=msg.azimuth_error_rad,
        rudder_angle_rad=msg.rudder_angle_rad, cross_track_normalized=msg.cross_track_normalized,
        azimuth_error_normalized=msg.azimuth_error_normalized, turn_direction=msg.turn_direction,
        invalid_reason=msg.invalid_reason if known else f"unknown phase {msg.phase}",
        position_source=int(msg.position_source), fix_lost_s=msg.fix_lost_s, yaw_rate_rad_s=msg.yaw_rate_rad_s,
        speed_mps=msg.speed_mps, normalization_speed_mps=msg.normalization_speed_mps,
    )


class LqgControllerNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        p = declare_parameters(self, PARAMETERS, check=self.check_parameters, apply=self.apply_parameters,
                               default_name=NODE_NAME)
        if not p["controller_file"]:
            raise ValueError("parameter controller_file is required (a file written by `design`)")
        try:
            self.design = load_controller(p["controller_file"])
        except ModelFileError as exc:
            raise ValueError(f"controller file rejected: {exc}") from exc
        try:
            self.loop = ControlLoop.from_parameters(self.design, p)
        except DesignError as exc:
            raise ValueError(f"heading hold: {exc}") from exc
        if self.loop.heading_hold_note:
            self.get_logger().warning(self.loop.heading_hold_note)
        lever, policy = self.loop.heading_hold.lever_m, self.loop.policy
        note = "" if p["heading_hold_lever_m"] > 0 or self.loop.heading_hold_note else " (from the model)"
        self.timeout_ns = round(p["track_error_timeout_s"] * 1e9)
        self.period_ns = round(self.design.model.dt_s * 1e9)
        self.last_input_ns = self.get_clock().now().nanoseconds  # the last track error's stamp (at start: the start)
        self.deadline_ns = self.last_input_ns + self.timeout_ns
        self.last_command: RudderCommand | None = None
        self.last_failsafe = Failsafe.NONE
        self.gate_burst = 0
        self.deadline_missed = False
        self.command_pub = self.create_publisher(RudderCommand, "rudder/command", GNC_OUTPUT_QOS)
        self.wing_pub = self.create_publisher(WingCommand, "wing/command", GNC_OUTPUT_QOS)
        self.state_pub = self.create_publisher(ControllerState, "controller/state", GNC_OUTPUT_QOS)
        self.create_subscription(TrackError, "track_error", self.on_track_error, COMMAND_QOS)
        self.deadline_timer = self.create_timer(self.timeout_ns / 1e9, self.on_deadline)
        self.get_logger().info(
            f"{self.design.kind.name} controller, order {self.design.model.n_states}, "
            f"K = {np.round(self.design.k, 4).tolist()}, limit {self.design.rudder_rate_limit_rad_s:.3f} rad/s; "
            f"fix lost: {policy.on_fix_lost.value} (dead reckoning to {policy.dead_reckoning_max_s:g} s, heading hold to "
            f"{policy.heading_hold_max_s:g} s, lever {lever:.2f} m{note}), then centre; safe command "
            f"{p['track_error_timeout_s']:g} s after the last track error"
        )

    def check_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters, checked as at start (ValueError: refused); nothing changes here."""
        LoopSettings.from_parameters(p)

    def apply_parameters(self, p: dict[str, Any], changed: frozenset[str]) -> None:
        """A set of live parameters that passed :meth:`check_parameters`, in force from the next track error."""
        self.loop.configure(LoopSettings.from_parameters(p))
        self.timeout_ns = round(p["track_error_timeout_s"] * 1e9)
        self.get_logger().info("parameters set: " + ", ".join(f"{name} = {p[name]!r}" for name in sorted(changed)))

    def arm_deadline(self, deadline_ns: int, now_ns: int) -> None:
        """The deadline at `deadline_ns` on the node's clock (one timer, re-armed: its period changed, then restarted)."""
        self.deadline_ns = deadline_ns
        self.deadline_timer.timer_period_ns = max(deadline_ns - now_ns, _MIN_DELAY_NS)
        self.deadline_timer.reset()

    def on_track_error(self, msg: TrackError) -> None:
        now_ns = self.get_clock().now().nanoseconds
        decision = self.loop.step(control_input(msg), now_ns)
        if decision is None:
            if self.last_command is not None and msg.header.stamp == self.last_command.header.stamp:
                self.command_pub.publish(self.last_command)  # the same track error again: the same answer
                return
            c = self.loop.counters
            self.get_logger().warning(f"track error stamped {stamp_to_ns(msg.header.stamp) / 1e9:.3f} s refused "
                                      f"(duplicates {c.duplicates}, out of order {c.out_of_order})",
                                      throttle_duration_sec=5.0)
            return
        self.last_input_ns = decision.stamp_ns
        self.arm_deadline(decision.stamp_ns + self.timeout_ns, now_ns)
        if self.deadline_missed:
            self.deadline_missed = False
            self.get_logger().info("track errors again after the deadline's safe command")
        self.publish(decision, line_id=int(msg.line_id))

    def on_deadline(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if now_ns < self.deadline_ns:  # a track error came as the timer fired: re-armed already
            return
        decision = self.loop.deadline(now_ns, since_ns=self.last_input_ns)
        if not self.deadline_missed:
            self.deadline_missed = True
            self.get_logger().warning(f"{decision.message}: safe command sent, again every {self.period_ns / 1e9:g} s "
                                      f"until a track error comes")
        self.arm_deadline(now_ns + self.period_ns, now_ns)
        self.publish(decision, line_id=max(self.loop.line_id, 0))

    def publish(self, d: ControlDecision, *, line_id: int) -> None:
        stamp = ns_to_stamp(d.stamp_ns)
        cmd = RudderCommand()
        cmd.header.stamp = stamp
        cmd.mode, cmd.rudder_rate_rad_s, cmd.saturated = int(d.kind), float(d.rudder_rate_rad_s), bool(d.saturated)
        self.command_pub.publish(cmd)
        self.last_command = cmd
        wing = WingCommand()
        wing.header.stamp = stamp
        wing.mode = int(d.wing)
        wing.reason = d.failsafe_reason if d.wing is WingMode.FEATHER else ""
        self.wing_pub.publish(wing)
        state = ControllerState()
        state.header.stamp = stamp
        state.kind, state.status, state.status_message = int(self.design.kind), int(d.status), d.message
        state.line_id = line_id
        if d.y is not None and d.x_hat is not None and d.innovation is not None:
            state.measurement, state.state_estimate, state.innovation = d.y.tolist(), d.x_hat.tolist(), d.innovation.tolist()
        state.rudder_rate_command_rad_s, state.saturated = float(d.rudder_rate_rad_s), bool(d.saturated)
        state.failsafe, state.failsafe_reason = int(d.failsafe), d.failsafe_reason
        state.disturbances_frozen = d.disturbances_frozen
        state.estimator_resets, state.gated_fixes = self.loop.counters.gate_resets, self.loop.counters.gated
        self.state_pub.publish(state)
        self.log_changes(d)

    def log_changes(self, d: ControlDecision) -> None:
        """One line per failsafe change and per burst of gated innovations, not one per step."""
        if d.failsafe is not self.last_failsafe:
            if d.failsafe is Failsafe.NONE:
                self.get_logger().info(f"failsafe {self.last_failsafe.name.lower()} ended")
            else:
                self.get_logger().warning(f"failsafe {d.failsafe.name.lower()}: {d.failsafe_reason}")
            self.last_failsafe = d.failsafe
        if d.gated:
            if self.gate_burst == 0:
                self.get_logger().warning(d.message)
            self.gate_burst += 1
        elif self.gate_burst:
            reset = d.status is LoopStatus.RESET  # a diagnostic event: counted in ControllerState.estimator_resets
            (self.get_logger().warning if reset else self.get_logger().info)(
                f"innovation gate: a burst of {self.gate_burst} gated steps ended ({d.message or 'accepted'})"
                + (f"; {self.loop.counters.gate_resets} gate resets since start" if reset else ""))
            self.gate_burst = 0

    def on_shutdown(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        decision = self.loop.safe_command(now_ns, "controller shutting down: rudder centred, wing feathered")
        self.publish(decision, line_id=max(self.loop.line_id, 0))


def main(args: list[str] | None = None) -> int:
    return run_node(LqgControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
