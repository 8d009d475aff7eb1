"""The lqg_controller node in-process, on real rclpy and DDS: commands by stamp, holds, gaps, refused stamps,
the failsafe stages, the wing command, the innovation gate and the track-error deadline (on sim time).

Two controller files: the kinematic LQR, and an LQG designed on a model the
identification core identified from a short simulated pilot pass (as the boat's
controller is made), for the estimator paths (prediction through a gap or a
hold).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from atlantis_gnc.core.control import (
    ControllerKind,
    ControlLoop,
    LqgController,
    design_controller,
    measurement,
    save_controller,
)
from atlantis_gnc.core.identification import identify
from atlantis_gnc.core.model import Normalization
from atlantis_gnc.nodes.lqg_controller import LqgControllerNode, control_input
from atlantis_msgs.msg import ControllerState, RudderCommand, TrackError, WingCommand
from atlantis_ros.qos import COMMAND_QOS
from atlantis_ros.stamps import ns_to_stamp, stamp_to_ns
from harness import gnc_systems
from harness.closed_loop import kinematic_controller
from harness.pytest_plugin import spin_until

RATE_MAX = math.radians(25)
PERIOD_NS = 200_000_000


@pytest.fixture(scope="module")
def lqg_file(tmp_path_factory):
    """An LQG on a 4th-order model identified from one 150 m simulated pilot pass (seeded, a few seconds)."""
    records = gnc_systems.pilot_records(speeds_mps=(2.5,), passes_per_speed=1, length_m=150.0, seed=1)
    model = identify(records, p=20, order=4, normalization=Normalization.EXACT, refine_gain=False).model
    design = design_controller(model, cross_track_max=0.15, rudder_rate_max_rad_s=RATE_MAX)
    return save_controller(tmp_path_factory.mktemp("lqg") / "controller.yaml", design)


@pytest.fixture(scope="module")
def kinematic_file(tmp_path_factory):
    return kinematic_controller(tmp_path_factory.mktemp("kinematic") / "controller.yaml")


class Harness:
    """The node and a probe in one executor. The deadline is 10 s unless a test sets it, so that on the wall clock of a
    busy machine no safe command comes between a test's track errors (the deadline is tested on sim time)."""

    def __init__(self, context, controller_file, **overrides):
        params = {"controller_file": str(controller_file), "track_error_timeout_s": 10.0, **overrides}
        self.node = LqgControllerNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.probe = Node("probe", context=context)
        self.commands: list[RudderCommand] = []
        self.states: list[ControllerState] = []
        self.wings: list[WingCommand] = []
        self.probe.create_subscription(RudderCommand, "/atlantis/rudder/command", self.commands.append, COMMAND_QOS)
        self.probe.create_subscription(ControllerState, "/atlantis/controller/state", self.states.append, COMMAND_QOS)
        self.probe.create_subscription(WingCommand, "/atlantis/wing/command", self.wings.append, COMMAND_QOS)
        self.pub = self.probe.create_publisher(TrackError, "/atlantis/track_error", COMMAND_QOS)
        self.clock_pub = self.probe.create_publisher(Clock, "/clock", 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.spin_until(lambda: self.pub.get_subscription_count() > 0 and self.node.command_pub.get_subscription_count() > 0
                        and self.node.state_pub.get_subscription_count() > 0 and self.node.wing_pub.get_subscription_count() > 0)

    def spin_until(self, condition, timeout_s=10.0):
        spin_until(self.executor, condition, timeout_s, what="the node", spin_s=0.02)

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def track_error(self, stamp_ns: int | None = None, **fields) -> TrackError:
        msg = TrackError(valid=True, phase=TrackError.PHASE_TRACKING, line_id=1, normalization=TrackError.NORMALIZATION_EXACT)
        msg.header.stamp = ns_to_stamp(self.now_ns() if stamp_ns is None else stamp_ns)
        for key, value in fields.items():
            setattr(msg, key, value)
        return msg

    def publish(self, msg: TrackError) -> None:
        self.pub.publish(msg)

    def send(self, stamp_ns: int | None = None, **fields) -> tuple[RudderCommand, ControllerState]:
        """One track error; its command and controller state (both stamped with the track error's stamp).

        Its wing command (the same stamp) is then in `self.wings` (see :meth:`wing_at`)."""
        msg = self.track_error(stamp_ns, **fields)
        before_c, before_s, before_w = len(self.commands), len(self.states), len(self.wings)
        self.pub.publish(msg)
        self.spin_until(lambda: any(c.header.stamp == msg.header.stamp for c in self.commands[before_c:])
                        and any(s.header.stamp == msg.header.stamp for s in self.states[before_s:])
                        and any(w.header.stamp == msg.header.stamp for w in self.wings[before_w:]))
        return (next(c for c in self.commands[before_c:] if c.header.stamp == msg.header.stamp),
                next(s for s in self.states[before_s:] if s.header.stamp == msg.header.stamp))

    def wing_at(self, stamp) -> WingCommand:
        return next(w for w in reversed(self.wings) if w.header.stamp == stamp)

    def set_clock(self, ns: int) -> None:
        """Publish /clock = ns; return once the node's clock reads it and its due timers have run."""
        self.clock_pub.publish(Clock(clock=ns_to_stamp(ns)))
        self.spin_until(lambda: self.now_ns() == ns)
        for _ in range(5):
            self.executor.spin_once(timeout_sec=0.0)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture(params=["kinematic", "lqg"])
def harness(request, ros_context):
    h = Harness(ros_context, request.getfixturevalue(f"{request.param}_file"))
    yield h
    h.close()


@pytest.fixture
def lqg(ros_context, lqg_file):
    """The LQG node with a long stale limit, so that no watchdog hold can come between the test's track errors."""
    h = Harness(ros_context, lqg_file, stale_after_s=10.0)
    yield h
    h.close()


@pytest.fixture
def sim_time_lqg(ros_context, lqg_file):
    """The LQG node on sim time (the probe publishes /clock), its deadline 0.3 s, as the simulation runs it."""
    h = Harness(ros_context, lqg_file, use_sim_time=True, track_error_timeout_s=0.3, stale_after_s=10.0)
    yield h
    h.close()


def y_of(msg: TrackError) -> np.ndarray:
    return measurement(msg, normalized=True, cross_track_limit_m=5.0)


def test_a_valid_track_error_gives_a_bounded_control_command_stamped_with_its_stamp(harness):
    cmd, state = harness.send(cross_track_normalized=0.5, azimuth_error_normalized=0.0, rudder_angle_rad=0.0)
    assert state.status == ControllerState.STATUS_RESET and state.status_message == "estimator reset for line 1"
    # the LQG's first answer: 0 from x_hat = 0 (predictor form), or toward the line from the offset the governor's
    # reference leaves to close (core.control.governor: the estimate starts there)
    assert cmd.rudder_rate_rad_s < 0 or (harness.node.design.kind is ControllerKind.LQG and cmd.rudder_rate_rad_s == 0.0)
    cmd, state = harness.send(cross_track_normalized=0.5, azimuth_error_normalized=0.0, rudder_angle_rad=0.0)
    assert cmd.mode == RudderCommand.MODE_CONTROL and state.status == ControllerState.STATUS_ACTIVE
    assert math.isfinite(cmd.rudder_rate_rad_s) and cmd.rudder_rate_rad_s < 0  # steer back to starboard
    assert abs(cmd.rudder_rate_rad_s) <= RATE_MAX + 1e-12
    assert state.rudder_rate_command_rad_s == cmd.rudder_rate_rad_s
    assert state.kind == int(harness.node.design.kind)


@pytest.mark.parametrize(
    "fields, reason",
    [
        ({"valid": False, "invalid_reason": "rudder angle frozen: unchanged for 2.10 s"},
         "track error invalid: rudder angle frozen: unchanged for 2.10 s"),
        ({"cross_track_normalized": float("nan")}, "track error has non-finite values"),
        ({"rudder_angle_rad": float("inf")}, "track error has non-finite values"),
        ({"normalization": TrackError.NORMALIZATION_PAPER}, "track error normalization 2, the controller's model expects 1"),
        ({"phase": 7}, "track error invalid: unknown phase 7"),
    ],
    ids=["invalid", "nan", "inf", "wrong-normalization", "unknown-phase"],
)
def test_a_bad_track_error_gives_the_hold_command_with_the_reason(harness, fields, reason):
    cmd, state = harness.send(**fields)
    assert cmd.mode == RudderCommand.MODE_HOLD and cmd.rudder_rate_rad_s == 0.0
    assert state.status == ControllerState.STATUS_HOLD and state.status_message == reason
    assert state.failsafe == ControllerState.FAILSAFE_NONE  # a short gap: the estimator predicts through it
    assert harness.wing_at(cmd.header.stamp).mode == WingCommand.MODE_TRIM


def test_a_stale_track_error_gives_the_hold_command(harness):
    two_seconds_ago = ns_to_stamp(harness.now_ns() - 2_000_000_000)  # (an older stamp than the last would be refused)
    cmd, state = harness.send(cross_track_normalized=0.5, header=Header(stamp=two_seconds_ago))
    assert cmd.mode == RudderCommand.MODE_HOLD and cmd.rudder_rate_rad_s == 0.0
    assert state.status_message.startswith("track error stale by ")
    cmd, _ = harness.send(cross_track_normalized=0.5)
    assert cmd.mode == RudderCommand.MODE_CONTROL


def test_far_off_the_line_the_measurement_is_reported_whole_and_the_command_stays_within_the_limit(harness):
    """The governor (the default) shapes the reference, not the measurement (the clip's path: test_control_loop.py)."""
    assert harness.node.loop.governor is not None
    limit = harness.node.loop.cross_track_limit_m
    _, state = harness.send(cross_track_m=limit / 2, cross_track_normalized=limit / 8, azimuth_error_normalized=0.1,
                            rudder_angle_rad=0.05)
    assert list(state.measurement) == pytest.approx([limit / 8, 0.1, 0.05])
    cmd, state = harness.send(cross_track_m=40.0, cross_track_normalized=10.0, azimuth_error_normalized=0.1,
                              rudder_angle_rad=0.05)
    assert list(state.measurement) == pytest.approx([10.0, 0.1, 0.05])
    assert abs(cmd.rudder_rate_rad_s) <= RATE_MAX + 1e-12
    _, state = harness.send(cross_track_m=-40.0, cross_track_normalized=-10.0)
    assert state.measurement[0] == pytest.approx(-10.0)


def test_the_lqg_path_matches_the_controller_driven_by_hand(lqg):
    by_hand = LqgController(lqg.node.design)
    rng = np.random.default_rng(4)
    t0 = lqg.now_ns()
    for k in range(6):
        msg = lqg.track_error(t0 + k * PERIOD_NS, cross_track_normalized=float(rng.normal(0, 0.05)),
                              azimuth_error_normalized=float(rng.normal(0, 0.02)), rudder_angle_rad=float(rng.normal(0, 0.05)))
        cmd, state = lqg.send(stamp_to_ns(msg.header.stamp), cross_track_normalized=msg.cross_track_normalized,
                              azimuth_error_normalized=msg.azimuth_error_normalized, rudder_angle_rad=msg.rudder_angle_rad)
        expected = by_hand.step(y_of(msg))
        assert cmd.rudder_rate_rad_s == pytest.approx(expected.rudder_rate_rad_s, rel=1e-12, abs=1e-15)
        assert list(state.state_estimate) == pytest.approx(by_hand.x_hat.tolist(), rel=1e-12, abs=1e-15)
        assert state.status == (ControllerState.STATUS_RESET if k == 0 else ControllerState.STATUS_ACTIVE)
    assert state.kind == ControllerState.KIND_LQG and len(state.state_estimate) == 4


def test_hold_then_resume_predicts_the_held_period_with_the_hold(lqg):
    by_hand = LqgController(lqg.node.design)
    t0 = lqg.now_ns()
    first = lqg.track_error(t0, cross_track_normalized=0.05, azimuth_error_normalized=0.01, rudder_angle_rad=0.02)
    lqg.send(t0, cross_track_normalized=0.05, azimuth_error_normalized=0.01, rudder_angle_rad=0.02)
    by_hand.step(y_of(first))
    cmd, state = lqg.send(t0 + PERIOD_NS, valid=False, invalid_reason="GPS reports no fix")
    assert cmd.mode == RudderCommand.MODE_HOLD and state.status_message == "track error invalid: GPS reports no fix"
    by_hand.predict(0.0)
    third = lqg.track_error(t0 + 2 * PERIOD_NS, cross_track_normalized=0.04, azimuth_error_normalized=0.01, rudder_angle_rad=0.0)
    cmd, state = lqg.send(t0 + 2 * PERIOD_NS, cross_track_normalized=0.04, azimuth_error_normalized=0.01, rudder_angle_rad=0.0)
    expected = by_hand.step(y_of(third))
    assert cmd.mode == RudderCommand.MODE_CONTROL and state.status == ControllerState.STATUS_ACTIVE
    assert list(state.state_estimate) == pytest.approx(by_hand.x_hat.tolist(), rel=1e-12, abs=1e-15)
    assert cmd.rudder_rate_rad_s == pytest.approx(expected.rudder_rate_rad_s, rel=1e-12, abs=1e-15)
    c = lqg.node.loop.counters
    assert (c.holds, c.predicted_periods, c.hold_reasons) == (1, 1, {"track error invalid": 1})


def test_a_gap_is_predicted_with_the_command_in_force(lqg):
    """Stamps 0.6 s apart: two periods without a measurement, predicted with the command in force: the last one for
    the first period (the actuator keeps it 0.3 s, its DBC contract), then 0."""
    by_hand = LqgController(lqg.node.design)
    t0 = lqg.now_ns()
    values = [dict(cross_track_normalized=0.06, azimuth_error_normalized=0.0, rudder_angle_rad=0.0),
              dict(cross_track_normalized=0.05, azimuth_error_normalized=-0.01, rudder_angle_rad=-0.01),
              dict(cross_track_normalized=0.03, azimuth_error_normalized=-0.02, rudder_angle_rad=-0.03)]
    stamps = [t0, t0 + PERIOD_NS, t0 + 4 * PERIOD_NS]
    for stamp, v in zip(stamps[:2], values[:2], strict=True):
        cmd, _ = lqg.send(stamp, **v)
        sent = by_hand.step(y_of(lqg.track_error(stamp, **v))).rudder_rate_rad_s
        assert cmd.rudder_rate_rad_s == pytest.approx(sent, rel=1e-12, abs=1e-15)
    assert sent != 0.0
    cmd, state = lqg.send(stamps[2], **values[2])
    by_hand.predict(sent)
    by_hand.predict(0.0)
    expected = by_hand.step(y_of(lqg.track_error(stamps[2], **values[2])))
    assert stamp_to_ns(cmd.header.stamp) == stamps[2] and state.status == ControllerState.STATUS_ACTIVE
    assert list(state.state_estimate) == pytest.approx(by_hand.x_hat.tolist(), rel=1e-12, abs=1e-15)
    assert cmd.rudder_rate_rad_s == pytest.approx(expected.rudder_rate_rad_s, rel=1e-12, abs=1e-15)
    c = lqg.node.loop.counters
    assert (c.gaps, c.predicted_periods, c.steps) == (1, 2, 3)


def test_a_duplicate_stamp_gets_no_new_step_and_an_older_one_no_command(lqg):
    """The track error just answered, again, gets the same command again (the lockstep handshake repeats a
    step); the estimator does not step again. An older stamp gets nothing."""
    t0 = lqg.now_ns()
    lqg.send(t0, cross_track_normalized=0.05)
    first, state = lqg.send(t0 + PERIOD_NS, cross_track_normalized=0.05)
    x_hat = list(state.state_estimate)
    states_before = len(lqg.states)
    lqg.publish(lqg.track_error(t0 + PERIOD_NS, cross_track_normalized=0.5))  # the same stamp again, other values
    lqg.publish(lqg.track_error(t0, cross_track_normalized=0.5))  # an older one
    cmd, state = lqg.send(t0 + 2 * PERIOD_NS, cross_track_normalized=0.05)  # reliable, in order: those came first
    answered = [stamp_to_ns(c.header.stamp) for c in lqg.commands if c.mode != RudderCommand.MODE_HOLD]
    assert answered == [t0, t0 + PERIOD_NS, t0 + PERIOD_NS, t0 + 2 * PERIOD_NS]
    repeat = [c for c in lqg.commands if c.header.stamp == first.header.stamp]
    assert len(repeat) == 2 and repeat[1] == first  # the same answer, not one computed from the new values
    assert len(lqg.states) == states_before + 1  # no controller state for the refused ones
    c = lqg.node.loop.counters
    assert (c.duplicates, c.out_of_order, c.steps) == (1, 1, 3)
    by_hand = LqgController(lqg.node.design)
    for k in range(2):
        by_hand.step(y_of(lqg.track_error(t0 + k * PERIOD_NS, cross_track_normalized=0.05)))
    assert x_hat == pytest.approx(by_hand.x_hat.tolist(), rel=1e-12, abs=1e-15)
    expected = by_hand.step(y_of(lqg.track_error(t0 + 2 * PERIOD_NS, cross_track_normalized=0.05)))
    assert cmd.rudder_rate_rad_s == pytest.approx(expected.rudder_rate_rad_s, rel=1e-12, abs=1e-15)


def test_a_bad_controller_file_stops_the_node_with_a_clear_message(ros_context, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: something-else\n")
    with pytest.raises(ValueError, match="controller file rejected: .*expected format 'atlantis_gnc/controller'"):
        LqgControllerNode(context=ros_context, parameter_overrides=[Parameter("controller_file", value=str(bad))])


def test_without_a_controller_file_the_node_does_not_start(ros_context):
    with pytest.raises(ValueError, match="parameter controller_file is required"):
        LqgControllerNode(context=ros_context)


def test_a_bad_failsafe_parameter_stops_the_node_with_a_clear_message(ros_context, lqg_file):
    with pytest.raises(ValueError, match="on_fix_lost must be one of dead_reckon | heading_hold | centre; found 'loiter'"):
        LqgControllerNode(context=ros_context, parameter_overrides=[
            Parameter("controller_file", value=str(lqg_file)), Parameter("on_fix_lost", value="loiter")])
    with pytest.raises(ValueError, match="heading_hold_max_s .* must be >= dead_reckoning_max_s"):
        LqgControllerNode(context=ros_context, parameter_overrides=[
            Parameter("controller_file", value=str(lqg_file)), Parameter("heading_hold_max_s", value=1.0)])


# --- failsafes ------------------------------------------------------------


def test_mission_end_centres_the_rudder_and_feathers_the_wing(harness):
    cmd, state = harness.send(cross_track_normalized=0.05)
    assert harness.wing_at(cmd.header.stamp).mode == WingCommand.MODE_TRIM and harness.wing_at(cmd.header.stamp).reason == ""
    cmd, state = harness.send(phase=TrackError.PHASE_DONE)
    assert cmd.mode == RudderCommand.MODE_SAFE and cmd.rudder_rate_rad_s == 0.0
    assert state.status == ControllerState.STATUS_HOLD and state.failsafe == ControllerState.FAILSAFE_MISSION_END
    assert state.failsafe_reason == "mission done or none given: rudder centred, wing feathered"
    wing = harness.wing_at(cmd.header.stamp)
    assert wing.mode == WingCommand.MODE_FEATHER and wing.reason == state.failsafe_reason


def test_a_fix_loss_runs_the_stages_dead_reckoning_heading_hold_centre_then_back_on_gps(ros_context, lqg_file):
    h = Harness(ros_context, lqg_file, stale_after_s=10.0, dead_reckoning_max_s=1.0, heading_hold_max_s=2.0)
    try:
        t0 = h.now_ns()
        gps = dict(cross_track_m=0.1, cross_track_normalized=0.016, normalization_speed_mps=2.5, speed_mps=2.5)
        for k in range(5):
            cmd, state = h.send(t0 + k * PERIOD_NS, **gps)
            assert state.failsafe == ControllerState.FAILSAFE_NONE
        dr = dict(gps, position_source=TrackError.SOURCE_DEAD_RECKONING)
        cmd, state = h.send(t0 + 5 * PERIOD_NS, fix_lost_s=0.8, **dr)
        assert cmd.mode == RudderCommand.MODE_CONTROL and state.status == ControllerState.STATUS_ACTIVE
        assert state.failsafe == ControllerState.FAILSAFE_DEAD_RECKONING
        assert state.failsafe_reason == "fix lost 0.8 s: LQG on the dead-reckoned cross-track (up to 1 s)"
        assert len(state.state_estimate) == 4  # the estimator runs on the dead-reckoned track error
        psi = math.radians(4.0)
        cmd, state = h.send(t0 + 6 * PERIOD_NS, fix_lost_s=1.4, azimuth_error_rad=psi, azimuth_error_normalized=psi / 2.5,
                            yaw_rate_rad_s=0.0, **dr)
        assert cmd.mode == RudderCommand.MODE_CONTROL and cmd.rudder_rate_rad_s < 0  # back to the course: to starboard
        assert state.failsafe == ControllerState.FAILSAFE_HEADING_HOLD and state.status_message == "heading hold"
        assert h.wing_at(cmd.header.stamp).mode == WingCommand.MODE_TRIM
        cmd, state = h.send(t0 + 7 * PERIOD_NS, fix_lost_s=2.2, **dr)
        assert cmd.mode == RudderCommand.MODE_SAFE and state.failsafe == ControllerState.FAILSAFE_CENTRE_RUDDER
        wing = h.wing_at(cmd.header.stamp)
        assert wing.mode == WingCommand.MODE_FEATHER and wing.reason == "fix lost 2.2 s: rudder centred, wing feathered"
        cmd, state = h.send(t0 + 8 * PERIOD_NS, **gps)
        assert cmd.mode == RudderCommand.MODE_CONTROL and state.failsafe == ControllerState.FAILSAFE_NONE
        assert state.status == ControllerState.STATUS_RESET and h.wing_at(cmd.header.stamp).mode == WingCommand.MODE_TRIM
    finally:
        h.close()


def test_invalid_track_errors_hold_for_the_short_gap_then_centre(ros_context, lqg_file):
    h = Harness(ros_context, lqg_file, stale_after_s=10.0, max_gap_periods=2)
    try:
        t0 = h.now_ns()
        h.send(t0, cross_track_normalized=0.02)
        modes = [h.send(t0 + k * PERIOD_NS, valid=False, invalid_reason="GPS reports no fix")[0].mode for k in range(1, 5)]
        assert modes == [RudderCommand.MODE_HOLD] * 2 + [RudderCommand.MODE_SAFE] * 2
        state = h.states[-1]
        assert state.failsafe == ControllerState.FAILSAFE_CENTRE_RUDDER
        assert state.status_message.startswith("track error invalid: GPS reports no fix (4 periods without a usable")
        assert h.wing_at(state.header.stamp).mode == WingCommand.MODE_FEATHER
    finally:
        h.close()


def test_a_50_m_outlier_is_gated_and_said_so(lqg):
    rng = np.random.default_rng(7)
    t0 = lqg.now_ns()
    core = ControlLoop(lqg.node.design)  # the core the node adapts, fed the same track errors
    for k in range(14):
        y_m = float(rng.normal(0, 0.2)) if k < 13 else 50.0
        msg = lqg.track_error(t0 + k * PERIOD_NS, cross_track_m=y_m, cross_track_normalized=y_m / 6.25,
                              normalization_speed_mps=2.5, speed_mps=2.5)
        cmd, state = lqg.send(t0 + k * PERIOD_NS, cross_track_m=y_m, cross_track_normalized=y_m / 6.25,
                              normalization_speed_mps=2.5, speed_mps=2.5)
        expected = core.step(control_input(msg), stamp_to_ns(msg.header.stamp))
        assert cmd.rudder_rate_rad_s == pytest.approx(expected.rudder_rate_rad_s, rel=1e-12, abs=1e-15)
    assert expected.gated and lqg.node.loop.counters.gated == 1
    assert state.status == ControllerState.STATUS_ACTIVE and cmd.mode == RudderCommand.MODE_CONTROL
    assert state.status_message.startswith("innovation gated: cross-track +")
    assert state.status_message.endswith("predicted (1 in a row, 1 in all)")
    assert state.measurement[0] == pytest.approx(50.0 / 6.25)  # what was measured, though not used


def test_without_track_errors_the_safe_command_comes_at_the_deadline_on_sim_time(sim_time_lqg):
    """On sim time, as in lockstep: while each step's track error comes before the clock passes the step, no safe
    command; when they stop, MODE_SAFE stamped at the deadline (the last stamp + 0.3 s here, before 0.4 s), then
    again every GNC period, until a track error comes."""
    h = sim_time_lqg

    def safes() -> list[int]:
        return [stamp_to_ns(c.header.stamp) for c in h.commands if c.mode == RudderCommand.MODE_SAFE]

    t0 = 1_000 * 1_000_000_000
    h.set_clock(t0)
    h.spin_until(lambda: len(safes()) == 1)
    assert safes() == [t0]  # nothing came since the node started: the safe command at the clock's first reading
    for k in range(20):  # lockstep: the clock waits at each step for its command, then moves on
        t = t0 + (k + 1) * PERIOD_NS
        h.set_clock(t)
        cmd, _ = h.send(t, cross_track_normalized=0.01)
        assert cmd.mode == RudderCommand.MODE_CONTROL
        h.set_clock(t + PERIOD_NS // 2)
    # the start's safe command again one period later (the first step's clock, before its track error); none after
    assert safes() == [t0, t0 + PERIOD_NS]
    last = t0 + 20 * PERIOD_NS
    for offset_ms in (150, 200, 250, 290, 300):
        h.set_clock(last + offset_ms * 1_000_000)
    h.spin_until(lambda: len(safes()) == 3)
    assert safes()[2] == last + 300_000_000  # at the deadline, not a poll later
    stamp = ns_to_stamp(last + 300_000_000)
    h.spin_until(lambda: any(s.header.stamp == stamp for s in h.states) and any(w.header.stamp == stamp for w in h.wings))
    state = next(s for s in h.states if s.header.stamp == stamp)
    assert state.failsafe == ControllerState.FAILSAFE_CENTRE_RUDDER
    assert state.status_message == "no track error for 0.30 s: rudder centred, wing feathered"
    assert h.wing_at(stamp).mode == WingCommand.MODE_FEATHER
    h.set_clock(last + 400_000_000)
    h.set_clock(last + 500_000_000)
    h.spin_until(lambda: len(safes()) == 4)
    assert safes()[3] == last + 500_000_000  # repeated every GNC period
    back = last + 600_000_000
    h.set_clock(back)
    cmd, state = h.send(back, cross_track_normalized=0.01)
    assert cmd.mode == RudderCommand.MODE_CONTROL and state.status == ControllerState.STATUS_RESET
    h.set_clock(back + 100_000_000)
    h.set_clock(back + 200_000_000)
    cmd, _ = h.send(back + 200_000_000, cross_track_normalized=0.01)
    assert cmd.mode == RudderCommand.MODE_CONTROL
    h.set_clock(back + 300_000_000)
    cmd, _ = h.send(back + 400_000_000, cross_track_normalized=0.01)
    assert safes() == [t0, t0 + PERIOD_NS, last + 300_000_000, last + 500_000_000]  # re-armed by the track errors
