"""The line_guidance node in-process on real rclpy and DDS: SetMission and track errors."""

from __future__ import annotations

import time

import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus

from atlantis_gnc.core.geodesy import LocalTangentPlane
from atlantis_gnc.nodes.line_guidance import LineGuidanceNode
from atlantis_gnc.ros import COMMAND_QOS, SENSOR_QOS
from atlantis_msgs.msg import Line, RudderAngle, TrackError
from atlantis_msgs.srv import SetMission

ORIGIN = (36.8, -121.8)


def spin_until(executor, condition, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("timed out waiting on line_guidance")
        executor.spin_once(timeout_sec=0.02)


@pytest.fixture
def graph(ros_context):
    node = LineGuidanceNode(context=ros_context)
    probe = Node("probe", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    yield node, probe, executor
    executor.shutdown()
    node.destroy_node()
    probe.destroy_node()


def test_set_mission_then_track_error_from_fix_and_velocity(graph):
    node, probe, executor = graph
    errors: list[TrackError] = []
    probe.create_subscription(TrackError, "/atlantis/track_error", errors.append, COMMAND_QOS)
    client = probe.create_client(SetMission, "/atlantis/set_mission")
    spin_until(executor, client.service_is_ready)

    plane = LocalTangentPlane(*ORIGIN)
    end = plane.to_geodetic(500.0, 0.0)
    bad = client.call_async(SetMission.Request(lines=[Line(id=1, start_latitude_deg=ORIGIN[0], start_longitude_deg=ORIGIN[1],
                                                           end_latitude_deg=ORIGIN[0], end_longitude_deg=ORIGIN[1])]))
    spin_until(executor, bad.done)
    assert not bad.result().accepted and "apart" in bad.result().message
    good = client.call_async(SetMission.Request(lines=[Line(id=7, start_latitude_deg=ORIGIN[0], start_longitude_deg=ORIGIN[1],
                                                            end_latitude_deg=end[0], end_longitude_deg=end[1])]))
    spin_until(executor, good.done)
    assert good.result().accepted

    fix_pub = probe.create_publisher(NavSatFix, "/atlantis/gps/fix", SENSOR_QOS)
    vel_pub = probe.create_publisher(TwistStamped, "/atlantis/gps/velocity", SENSOR_QOS)
    rud_pub = probe.create_publisher(RudderAngle, "/atlantis/rudder/angle", SENSOR_QOS)
    lat, lon, _ = plane.to_geodetic(100.0, 1.5)

    def publish_sensors():
        stamp = node.get_clock().now().to_msg()
        fix = NavSatFix(latitude=lat, longitude=lon)
        fix.header.stamp, fix.status.status = stamp, NavSatStatus.STATUS_GBAS_FIX
        vel = TwistStamped()
        vel.header.stamp = stamp
        vel.twist.linear.x = 2.0
        fix_pub.publish(fix)
        vel_pub.publish(vel)
        rud_pub.publish(RudderAngle(angle_rad=0.02))

    def valid_error():
        publish_sensors()
        return any(e.valid for e in errors)

    spin_until(executor, valid_error)
    err = next(e for e in errors if e.valid)
    assert err.line_id == 7 and err.phase == TrackError.PHASE_TRACKING
    assert err.cross_track_m == pytest.approx(1.5, abs=0.01)
    assert err.along_track_m == pytest.approx(100.0, abs=0.01)
    assert err.cross_track_normalized == pytest.approx(1.5 / 4.0, abs=0.01)
    assert err.rudder_angle_rad == pytest.approx(0.02)


def test_without_mission_or_fix_the_track_error_is_invalid(graph):
    _, probe, executor = graph
    errors: list[TrackError] = []
    probe.create_subscription(TrackError, "/atlantis/track_error", errors.append, COMMAND_QOS)
    spin_until(executor, lambda: len(errors) >= 2)
    assert all(not e.valid and e.phase == TrackError.PHASE_DONE for e in errors)
