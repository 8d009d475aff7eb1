"""The lqg_controller node in-process, on real rclpy and DDS: safe commands on bad input."""

from __future__ import annotations

import math
import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from atlantis_gnc.core.kinematic import discretize, normalized_kinematic_model
from atlantis_gnc.core.lqg import ControllerKind, design_controller, save_controller
from atlantis_gnc.nodes.lqg_controller import LqgControllerNode
from atlantis_gnc.ros import COMMAND_QOS, ns_to_stamp
from atlantis_msgs.msg import RudderCommand, TrackError


@pytest.fixture
def controller_file(tmp_path):
    model = discretize(normalized_kinematic_model())
    design = design_controller(model, cross_track_max=0.15, rudder_rate_max_rad_s=math.radians(25),
                               kind=ControllerKind.KINEMATIC_LQR)
    return save_controller(tmp_path / "controller.yaml", design)


class Harness:
    def __init__(self, context, controller_file):
        self.node = LqgControllerNode(
            context=context, parameter_overrides=[Parameter("controller_file", value=str(controller_file))]
        )
        self.probe = Node("probe", context=context)
        self.commands: list[RudderCommand] = []
        self.probe.create_subscription(RudderCommand, "/atlantis/rudder/command", self.commands.append, COMMAND_QOS)
        self.pub = self.probe.create_publisher(TrackError, "/atlantis/track_error", COMMAND_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.spin_until(lambda: self.pub.get_subscription_count() > 0)

    def spin_until(self, condition, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError("timed out waiting on the node")
            self.executor.spin_once(timeout_sec=0.02)

    def send(self, **fields) -> RudderCommand:
        msg = TrackError(valid=True, phase=TrackError.PHASE_TRACKING, line_id=1, normalization=TrackError.NORMALIZATION_EXACT)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        for key, value in fields.items():
            setattr(msg, key, value)
        before = len(self.commands)
        self.pub.publish(msg)
        self.spin_until(lambda: any(c.header.stamp == msg.header.stamp for c in self.commands[before:]))
        return next(c for c in self.commands[before:] if c.header.stamp == msg.header.stamp)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def harness(ros_context, controller_file):
    h = Harness(ros_context, controller_file)
    yield h
    h.close()


def test_valid_track_error_gives_a_bounded_control_command(harness):
    cmd = harness.send(cross_track_normalized=0.5, azimuth_error_normalized=0.0, rudder_angle_rad=0.0)
    assert cmd.mode == RudderCommand.MODE_CONTROL
    assert math.isfinite(cmd.rudder_rate_rad_s) and cmd.rudder_rate_rad_s < 0  # steer back to starboard
    assert abs(cmd.rudder_rate_rad_s) <= math.radians(25) + 1e-12


@pytest.mark.parametrize(
    "fields",
    [
        {"valid": False},
        {"cross_track_normalized": float("nan")},
        {"rudder_angle_rad": float("inf")},
        {"normalization": TrackError.NORMALIZATION_PAPER},
    ],
    ids=["invalid", "nan", "inf", "wrong-normalization"],
)
def test_bad_track_error_gives_the_hold_command(harness, fields):
    cmd = harness.send(**fields)
    assert cmd.mode == RudderCommand.MODE_HOLD and cmd.rudder_rate_rad_s == 0.0


def test_stale_track_error_gives_the_hold_command(harness):
    cmd = harness.send(cross_track_normalized=0.5)
    assert cmd.mode == RudderCommand.MODE_CONTROL
    two_seconds_ago = ns_to_stamp(harness.node.get_clock().now().nanoseconds - 2_000_000_000)
    cmd = harness.send(cross_track_normalized=0.5, header=Header(stamp=two_seconds_ago))
    assert cmd.mode == RudderCommand.MODE_HOLD


def test_bad_controller_file_stops_the_node_with_a_clear_message(ros_context, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: something-else\n")
    with pytest.raises(ValueError, match="controller file rejected: .*expected format 'atlantis_gnc/controller'"):
        LqgControllerNode(context=ros_context, parameter_overrides=[Parameter("controller_file", value=str(bad))])


def test_far_off_the_line_the_cross_track_is_clipped_not_saturating_the_loop(harness):
    limit = harness.node.cross_track_limit_m
    def y(cross_track_m):
        msg = TrackError(cross_track_m=cross_track_m, cross_track_normalized=cross_track_m / 4.0,
                         azimuth_error_normalized=0.1, rudder_angle_rad=0.05)
        return harness.node.measurement(msg)
    assert y(limit / 2).tolist() == pytest.approx([limit / 8, 0.1, 0.05])
    assert y(40.0).tolist() == pytest.approx([limit / 4, 0.1, 0.05])
    assert y(-40.0)[0] == pytest.approx(-limit / 4)
