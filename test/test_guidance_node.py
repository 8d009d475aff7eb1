"""The line_guidance node in-process on real rclpy and DDS: SetMission, and a track error per paced fix.

The probe plays the CAN bridge and the simulator's clock: it publishes fixes,
velocities, rudder angles, headings and water speeds with the stamps of a
lockstep run (10 Hz GPS, 100 Hz rudder, heading and water speed) and /clock
(the node runs on sim time, as in simulation), and waits for the node to
have taken each batch before the next, so nothing depends on how fast the
machine is.
"""

from __future__ import annotations

import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import NavSatFix, NavSatStatus

from atlantis_gnc.core.navigation import LocalTangentPlane
from atlantis_gnc.nodes.line_guidance import LineGuidanceNode
from atlantis_msgs.msg import Heading, Line, RudderAngle, TrackError, WaterSpeed
from atlantis_msgs.msg import Mission as MissionMsg
from atlantis_msgs.srv import SetMission
from atlantis_ros.qos import COMMAND_QOS, LATCHED_QOS, SENSOR_STREAM_QOS
from atlantis_ros.stamps import ns_to_stamp, stamp_to_ns
from harness.pytest_plugin import spin_until

ORIGIN = (36.8, -121.8)
PLANE = LocalTangentPlane(*ORIGIN)
END = PLANE.to_geodetic(500.0, 0.0)
MS = 1_000_000
T0 = 1_000 * 1_000 * MS  # the run's stamps start at 1000 s (sim time)


class Graph:
    def __init__(self, context, **overrides):
        params = {"sample_wait_timeout_s": 1.0, "use_sim_time": True, **overrides}  # the wall-clock fallback never decides a test
        self.node = LineGuidanceNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.probe = Node("probe", context=context)
        self.errors: list[TrackError] = []
        self.probe.create_subscription(TrackError, "/atlantis/track_error", self.errors.append, COMMAND_QOS)
        self.fix_pub = self.probe.create_publisher(NavSatFix, "/atlantis/gps/fix", SENSOR_STREAM_QOS)
        self.vel_pub = self.probe.create_publisher(TwistStamped, "/atlantis/gps/velocity", SENSOR_STREAM_QOS)
        self.rud_pub = self.probe.create_publisher(RudderAngle, "/atlantis/rudder/angle", SENSOR_STREAM_QOS)
        self.hdg_pub = self.probe.create_publisher(Heading, "/atlantis/heading", SENSOR_STREAM_QOS)
        self.water_pub = self.probe.create_publisher(WaterSpeed, "/atlantis/water_speed", SENSOR_STREAM_QOS)
        self.clock_pub = self.probe.create_publisher(ClockMsg, "/clock", 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        pubs = (self.fix_pub, self.vel_pub, self.rud_pub, self.hdg_pub, self.water_pub, self.clock_pub)
        spin_until(self.executor, lambda: all(p.get_subscription_count() > 0 for p in pubs)
                   and self.node.publisher.get_subscription_count() > 0)

    def spin_until(self, condition, timeout_s=10.0):
        spin_until(self.executor, condition, timeout_s, what="line_guidance")

    # what the bridge would publish
    def fix(self, stamp_ns, east_m=100.0, north_m=1.5, status=NavSatStatus.STATUS_GBAS_FIX):
        lat, lon, _ = PLANE.to_geodetic(east_m, north_m)
        msg = NavSatFix(latitude=lat, longitude=lon)
        msg.header.stamp, msg.status.status = ns_to_stamp(stamp_ns), status
        self.fix_pub.publish(msg)

    def velocity(self, stamp_ns, east_mps=2.0, north_mps=0.0):
        msg = TwistStamped()
        msg.header.stamp = ns_to_stamp(stamp_ns)
        msg.twist.linear.x, msg.twist.linear.y = east_mps, north_mps
        self.vel_pub.publish(msg)

    def rudder(self, stamp_ns, angle_rad):
        msg = RudderAngle(angle_rad=angle_rad)
        msg.header.stamp = ns_to_stamp(stamp_ns)
        self.rud_pub.publish(msg)

    def heading(self, stamp_ns, yaw_rad, yaw_rate_rad_s=0.0):
        msg = Heading(yaw_rad=yaw_rad, yaw_rate_rad_s=yaw_rate_rad_s)
        msg.header.stamp = ns_to_stamp(stamp_ns)
        self.hdg_pub.publish(msg)

    def water_speed(self, stamp_ns, speed_mps=2.0):
        msg = WaterSpeed(speed_mps=speed_mps)
        msg.header.stamp = ns_to_stamp(stamp_ns)
        self.water_pub.publish(msg)

    def clock(self, stamp_ns):
        """Sim time to `stamp_ns`, and wait until the node's clock is there."""
        self.clock_pub.publish(ClockMsg(clock=ns_to_stamp(stamp_ns)))
        self.spin_until(lambda: self.node.get_clock().now().nanoseconds >= stamp_ns)

    def taken(self, name: str, stamp_ns: int) -> bool:
        samples = self.node.guidance.sync.buffers[name].samples
        return bool(samples) and samples[-1].stamp_ns >= stamp_ns

    def run(self, t_end_ms, *, rudder=lambda t_ms: 0.0001 * t_ms, heading=lambda t_ms: 0.00001 * t_ms, rudder_until_ms=None,
            t_start_ms=0, fix=lambda t_ms: {}, gps_silent=lambda t_ms: False):
        """Publish a lockstep run from T0 + t_start_ms to T0 + t_end_ms, 100 ms at a time, each batch taken before the
        next, then sim time to the batch's last sample. `fix(t_ms)`: keyword arguments of that fix (position, status);
        `gps_silent(t_ms)`: no fix or velocity at all then."""
        for batch in range(t_start_ms, t_end_ms + 1, 100):
            first = T0 + batch * MS
            silent = gps_silent(batch)
            for t in range(batch, min(batch + 100, t_end_ms + 1), 10):
                ns = T0 + t * MS
                if t % 100 == 0 and not silent:
                    self.fix(ns, **fix(t))
                    self.velocity(ns)
                if rudder_until_ms is None or t <= rudder_until_ms:
                    self.rudder(ns, rudder(t))
                self.heading(ns, heading(t))
                self.water_speed(ns)
            last = T0 + min(batch + 90, t_end_ms) * MS
            self.spin_until(lambda last=last, first=first, silent=silent: self.taken("heading", last)
                            and self.taken("water speed", last)
                            and (silent or (self.taken("GPS velocity", first) and self.node.guidance.sync._last_fix_ns == first)))
            self.clock(last)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def graph(ros_context):
    g = Graph(ros_context, lines=[ORIGIN[0], ORIGIN[1], END[0], END[1]])
    yield g
    g.close()


def test_set_mission_then_a_track_error_from_the_fix_and_its_samples(ros_context):
    g = Graph(ros_context)
    try:
        client = g.probe.create_client(SetMission, "/atlantis/set_mission")
        g.spin_until(client.service_is_ready)
        bad = client.call_async(SetMission.Request(lines=[Line(id=1, start_latitude_deg=ORIGIN[0], start_longitude_deg=ORIGIN[1],
                                                               end_latitude_deg=ORIGIN[0], end_longitude_deg=ORIGIN[1])]))
        g.spin_until(bad.done)
        assert not bad.result().accepted and "apart" in bad.result().message
        good = client.call_async(SetMission.Request(lines=[Line(id=7, start_latitude_deg=ORIGIN[0], start_longitude_deg=ORIGIN[1],
                                                                end_latitude_deg=END[0], end_longitude_deg=END[1])]))
        g.spin_until(good.done)
        assert good.result().accepted
        # guidance itself serves it: one node, as `ros2 node list` and `ros2 service list` show them
        served = ("/atlantis/set_mission", ["atlantis_msgs/srv/SetMission"])
        g.spin_until(lambda: served in g.probe.get_service_names_and_types_by_node("line_guidance", "/atlantis"))
        names = [n for n, ns in g.probe.get_node_names_and_namespaces() if ns == "/atlantis"]
        assert names.count("line_guidance") == 1 and not [n for n in names if n.startswith("line_guidance_")]
        g.rudder(T0, 0.02)
        g.heading(T0, 0.0)
        g.velocity(T0)
        g.fix(T0)
        g.spin_until(lambda: g.errors)
        (err,) = g.errors
        assert err.valid and err.invalid_reason == "" and stamp_to_ns(err.header.stamp) == T0
        assert err.line_id == 7 and err.phase == TrackError.PHASE_TRACKING
        assert err.cross_track_m == pytest.approx(1.5, abs=0.01)
        assert err.along_track_m == pytest.approx(100.0, abs=0.01)
        assert err.cross_track_normalized == pytest.approx(1.5 / 4.0, abs=0.01)
        assert err.rudder_angle_rad == pytest.approx(0.02)
    finally:
        g.close()


def test_one_track_error_per_paced_fix_stamped_with_the_fix_and_built_from_its_samples(graph):
    graph.run(1000)
    graph.spin_until(lambda: len(graph.errors) >= 6)
    stamps = [stamp_to_ns(e.header.stamp) for e in graph.errors]
    assert stamps == [T0 + k * 200 * MS for k in range(6)]  # every other 10 Hz fix: the GNC's 5 Hz
    assert all(e.valid for e in graph.errors)
    assert [e.rudder_angle_rad for e in graph.errors] == pytest.approx([0.0001 * k * 200 for k in range(6)])
    assert graph.node.guidance.sync.forced == 0 and graph.node.guidance.sync.fixes == 11


def test_samples_that_arrive_after_the_fix_are_the_ones_with_the_fix_stamp(graph):
    graph.rudder(T0 - 10 * MS, 0.05)
    graph.heading(T0 - 10 * MS, 0.01)
    graph.spin_until(lambda: graph.taken("rudder angle", T0 - 10 * MS) and graph.taken("heading", T0 - 10 * MS))
    graph.fix(T0)
    graph.spin_until(lambda: graph.node.guidance.sync.pending is not None)  # the node has the fix; no sample of its instant yet
    assert graph.errors == []
    graph.rudder(T0, 0.03)
    graph.rudder(T0 + 10 * MS, 0.07)  # and a later one, before the velocity comes
    graph.heading(T0, 0.02)
    graph.spin_until(lambda: graph.taken("rudder angle", T0 + 10 * MS) and graph.taken("heading", T0))
    assert graph.errors == []  # still waiting for the fix's velocity
    graph.velocity(T0)
    graph.spin_until(lambda: graph.errors)
    (err,) = graph.errors
    assert err.valid and stamp_to_ns(err.header.stamp) == T0
    assert err.rudder_angle_rad == pytest.approx(0.03)  # the fix's own, not the last one that came


def test_too_slow_for_a_course_the_heading_with_the_fix_stamp_is_used_even_when_it_comes_after_the_fix(graph):
    graph.heading(T0 - 10 * MS, 0.01)
    graph.rudder(T0, 0.0)
    graph.velocity(T0, east_mps=0.0)  # below min_course_speed_mps: the heading gives the course
    graph.spin_until(lambda: graph.taken("heading", T0 - 10 * MS) and graph.taken("GPS velocity", T0))
    graph.fix(T0)
    graph.spin_until(lambda: graph.node.guidance.sync.pending is not None)
    graph.heading(T0, 0.02)
    graph.heading(T0 + 10 * MS, 0.09)
    graph.spin_until(lambda: graph.errors)
    (err,) = graph.errors
    assert err.valid and stamp_to_ns(err.header.stamp) == T0
    assert err.azimuth_error_rad == pytest.approx(0.02, abs=1e-9)  # the line runs east (azimuth 0): psi = the fix's heading


def test_the_same_fix_again_gets_the_same_track_error_again_and_no_new_step(graph):
    graph.run(200)
    graph.spin_until(lambda: len(graph.errors) >= 2)
    steps = graph.node.guidance.sync.steps
    graph.fix(T0 + 200 * MS, east_m=300.0)  # the lockstep simulator resending its step (other values: not looked at)
    graph.spin_until(lambda: len(graph.errors) >= 3)
    assert graph.errors[2] == graph.errors[1] and graph.node.guidance.repeats == 1
    assert graph.node.guidance.sync.steps == steps
    graph.fix(T0 + 100 * MS)  # an older fix: refused, no answer
    graph.fix(T0 + 300 * MS)  # and the next one, which does not pace: no answer either
    graph.spin_until(lambda: graph.node.guidance.sync._last_fix_ns == T0 + 300 * MS)
    assert len(graph.errors) == 3 and graph.node.guidance.sync.out_of_order_fixes == 1


def test_a_stale_rudder_angle_makes_the_track_error_invalid_with_the_reason(graph):
    graph.run(400, rudder_until_ms=300)
    graph.spin_until(lambda: len(graph.errors) >= 3)
    assert [e.valid for e in graph.errors] == [True, True, False]
    bad = graph.errors[-1]
    assert stamp_to_ns(bad.header.stamp) == T0 + 400 * MS and bad.phase == TrackError.PHASE_TRACKING
    assert bad.invalid_reason == "rudder angle stale: 0.100 s old at the fix (limit 0.05 s)"


def test_a_frozen_rudder_angle_makes_the_track_error_invalid_with_the_reason(graph):
    graph.run(2200, rudder=lambda t_ms: 0.05)
    graph.spin_until(lambda: len(graph.errors) >= 12)
    assert [e.valid for e in graph.errors] == [True] * 10 + [False] * 2  # frozen from 2 s on
    assert graph.errors[10].invalid_reason == "rudder angle frozen: unchanged for 2.00 s"
    assert graph.errors[11].invalid_reason == "rudder angle frozen: unchanged for 2.20 s"


def test_a_fix_without_a_fix_status_and_no_good_fix_before_gives_an_invalid_track_error(graph):
    graph.rudder(T0, 0.0)
    graph.heading(T0, 0.0)
    graph.water_speed(T0)
    graph.velocity(T0)
    graph.fix(T0, status=NavSatStatus.STATUS_NO_FIX)
    graph.spin_until(lambda: graph.errors)
    (err,) = graph.errors
    assert not err.valid and stamp_to_ns(err.header.stamp) == T0
    assert err.invalid_reason == "GPS reports no fix; no dead reckoning: no good fix yet to dead-reckon from"
    assert err.position_source == TrackError.SOURCE_DEAD_RECKONING


def test_without_a_mission_each_paced_fix_gives_an_invalid_track_error(ros_context):
    g = Graph(ros_context)
    try:
        g.run(200)
        g.spin_until(lambda: len(g.errors) >= 2)
        assert [stamp_to_ns(e.header.stamp) for e in g.errors] == [T0, T0 + 200 * MS]
        assert all(not e.valid and e.phase == TrackError.PHASE_DONE and e.invalid_reason == "no mission" for e in g.errors)
    finally:
        g.close()


def test_a_missing_sample_is_waited_for_only_sample_wait_timeout_s(ros_context):
    g = Graph(ros_context, sample_wait_timeout_s=0.01, lines=[ORIGIN[0], ORIGIN[1], END[0], END[1]])
    try:
        g.rudder(T0, 0.0)
        g.velocity(T0)
        g.fix(T0)  # the heading of this instant never comes
        g.spin_until(lambda: g.errors)
        (err,) = g.errors
        assert not err.valid and err.invalid_reason == "no heading sample at or before the fix"
        assert g.node.guidance.sync.forced == 1
    finally:
        g.close()


# --- failsafes: dead reckoning, deadlines, outliers, mission checks ---------------------------


def moving_east(t_ms, **extra):
    """The fix of a boat running east along the line at 2 m/s (as the probe's velocity and water speed), 1.5 m to port."""
    return {"east_m": 100.0 + 2.0 * t_ms / 1000, "north_m": 1.5, **extra}


STEADY = {"heading": lambda t_ms: 1e-7 * t_ms}  # close to east, changing (not frozen)


def test_a_fix_without_satellites_for_5_s_gives_dead_reckoned_valid_steps_with_growing_fix_lost_s(graph):
    no_fix = lambda t: 1000 <= t < 6000  # noqa: E731
    graph.run(7000, fix=lambda t: moving_east(t, status=NavSatStatus.STATUS_NO_FIX if no_fix(t) else NavSatStatus.STATUS_GBAS_FIX),
              **STEADY)
    graph.spin_until(lambda: len(graph.errors) >= 36)
    by_stamp = {(stamp_to_ns(e.header.stamp) - T0) // MS: e for e in graph.errors}
    assert sorted(by_stamp) == list(range(0, 7001, 200))  # every step answered, at the fixes' stamps
    lost = [by_stamp[t] for t in range(1000, 6000, 200) if t % 200 == 0]
    assert all(e.valid and e.position_source == TrackError.SOURCE_DEAD_RECKONING for e in lost)
    assert [round(e.fix_lost_s, 3) for e in lost] == [round((t - 800) / 1000, 3) for t in range(1000, 6000, 200)]
    for t, e in zip(range(1000, 6000, 200), lost, strict=True):  # heading and water speed carry the boat on the line
        assert e.along_track_m == pytest.approx(100.0 + 2.0 * t / 1000, abs=0.02)
        assert e.cross_track_m == pytest.approx(1.5, abs=0.02)
        assert e.speed_mps == pytest.approx(2.0) and e.azimuth_error_rad == pytest.approx(1e-7 * t, abs=1e-9)
    back = by_stamp[6000]
    assert back.valid and back.position_source == TrackError.SOURCE_GPS and back.fix_lost_s == 0.0
    assert all(by_stamp[t].position_source == TrackError.SOURCE_GPS for t in range(0, 1000, 200))
    assert graph.node.guidance.gate.rejected == 0


def test_a_silent_gps_does_not_stop_the_loop_the_deadline_steps_come_at_the_expected_stamps(graph):
    silent = lambda t: 1000 <= t < 3000  # noqa: E731
    graph.run(4000, fix=moving_east, gps_silent=silent, **STEADY)
    graph.spin_until(lambda: len(graph.errors) >= 21)
    stamps = [(stamp_to_ns(e.header.stamp) - T0) // MS for e in graph.errors]
    assert stamps == list(range(0, 4001, 200))  # the GNC rate holds through the silence, on the fixes' phase
    for e in graph.errors:
        t = (stamp_to_ns(e.header.stamp) - T0) // MS
        assert e.valid
        if silent(t):
            assert e.position_source == TrackError.SOURCE_DEAD_RECKONING
            assert e.fix_lost_s == pytest.approx((t - 800) / 1000, abs=1e-9)
            assert e.along_track_m == pytest.approx(100.0 + 2.0 * t / 1000, abs=0.02)
        else:
            assert e.position_source == TrackError.SOURCE_GPS
    assert graph.node.guidance.sync.missing == 10


def test_a_fix_moved_50_m_is_rejected_counted_and_the_step_dead_reckoned(graph):
    jump_ms = 1400
    graph.run(2400, fix=lambda t: moving_east(t, north_m=51.5) if t == jump_ms else moving_east(t), **STEADY)
    graph.spin_until(lambda: len(graph.errors) >= 13)
    by_stamp = {(stamp_to_ns(e.header.stamp) - T0) // MS: e for e in graph.errors}
    jumped = by_stamp[jump_ms]
    assert jumped.valid and jumped.position_source == TrackError.SOURCE_DEAD_RECKONING
    assert jumped.cross_track_m == pytest.approx(1.5, abs=0.02) and jumped.fix_lost_s == pytest.approx(0.2)
    assert jumped.outliers_rejected == 1 and by_stamp[jump_ms - 200].outliers_rejected == 0
    after = by_stamp[jump_ms + 200]
    assert after.valid and after.position_source == TrackError.SOURCE_GPS and after.outliers_rejected == 1
    assert after.cross_track_m == pytest.approx(1.5, abs=0.01)


def test_a_persistent_offset_is_accepted_after_the_reaccept_count_of_consistent_fixes(ros_context):
    g = Graph(ros_context, lines=[ORIGIN[0], ORIGIN[1], END[0], END[1]], outlier_reaccept_count=5)
    try:
        g.run(2400, fix=lambda t: moving_east(t, north_m=31.5) if t >= 1000 else moving_east(t), **STEADY)
        g.spin_until(lambda: len(g.errors) >= 13)
        by_stamp = {(stamp_to_ns(e.header.stamp) - T0) // MS: e for e in g.errors}
        # every 10 Hz fix goes through the gate: those at 1.0-1.3 s are refused, the fifth (1.4 s) is accepted
        refused = [by_stamp[t] for t in (1000, 1200)]
        assert all(e.position_source == TrackError.SOURCE_DEAD_RECKONING and e.cross_track_m == pytest.approx(1.5, abs=0.02)
                   for e in refused)
        for t in range(1400, 2401, 200):
            assert by_stamp[t].position_source == TrackError.SOURCE_GPS
            assert by_stamp[t].cross_track_m == pytest.approx(31.5, abs=0.01) and by_stamp[t].outliers_rejected == 4
        assert g.node.guidance.gate.reaccepted == 1
    finally:
        g.close()


def call(g, client, request):
    future = client.call_async(request)
    g.spin_until(future.done, timeout_s=60.0)
    return future.result()


def test_set_mission_refuses_a_line_longer_than_the_tangent_plane_serves_and_bad_coordinates(ros_context):
    g = Graph(ros_context)
    try:
        client = g.probe.create_client(SetMission, "/atlantis/set_mission")
        g.spin_until(client.service_is_ready)
        far = PLANE.to_geodetic(20_000.0, 0.0)
        long = call(g, client, SetMission.Request(lines=[Line(id=1, start_latitude_deg=ORIGIN[0], start_longitude_deg=ORIGIN[1],
                                                              end_latitude_deg=far[0], end_longitude_deg=far[1])]))
        assert not long.accepted and "line 1 is 20.0 km long; the longest accepted is 10 km" in long.message
        bad = call(g, client, SetMission.Request(lines=[Line(id=2, start_latitude_deg=ORIGIN[0], start_longitude_deg=ORIGIN[1],
                                                             end_latitude_deg=float("nan"), end_longitude_deg=ORIGIN[1])]))
        assert not bad.accepted and "coordinates must be finite" in bad.message
        assert g.node.guidance.mission is None and g.node.guidance.offered is None
    finally:
        g.close()


def test_a_100000_line_mission_is_refused_by_its_count_while_the_steps_go_on(ros_context):
    g = Graph(ros_context, lines=[ORIGIN[0], ORIGIN[1], END[0], END[1]])
    try:
        client = g.probe.create_client(SetMission, "/atlantis/set_mission")
        g.spin_until(client.service_is_ready)
        line = Line(id=1, start_latitude_deg=ORIGIN[0], start_longitude_deg=ORIGIN[1], end_latitude_deg=END[0], end_longitude_deg=END[1])
        future = client.call_async(SetMission.Request(lines=[line] * 100_000))
        g.run(2000, fix=moving_east, **STEADY)  # the GNC steps while the request is on its way and checked
        g.spin_until(future.done, timeout_s=120.0)
        answer = future.result()
        assert not answer.accepted and "at most 1000 lines; found 100000" in answer.message
        g.spin_until(lambda: len(g.errors) >= 11)
        assert [(stamp_to_ns(e.header.stamp) - T0) // MS for e in g.errors] == list(range(0, 2001, 200))
        assert all(e.valid and e.line_id == 1 for e in g.errors)
    finally:
        g.close()


def test_the_mission_of_the_lines_parameter_is_latched_at_start_for_late_joiners(graph):
    missions: list[MissionMsg] = []
    graph.probe.create_subscription(MissionMsg, "/atlantis/mission", missions.append, LATCHED_QOS)
    graph.spin_until(lambda: missions)
    (line,) = missions[0].lines
    assert line.id == 1 and (line.start_latitude_deg, line.start_longitude_deg) == pytest.approx(ORIGIN)
    assert (line.end_latitude_deg, line.end_longitude_deg) == pytest.approx(END[:2])
    assert stamp_to_ns(missions[0].header.stamp) == 0


def test_a_mission_accepted_mid_run_is_swapped_in_at_the_next_step(graph):
    graph.run(400, fix=moving_east, **STEADY)
    graph.spin_until(lambda: len(graph.errors) >= 3)
    client = graph.probe.create_client(SetMission, "/atlantis/set_mission")
    graph.spin_until(client.service_is_ready)
    west = PLANE.to_geodetic(-500.0, 0.0)
    answer = call(graph, client, SetMission.Request(lines=[Line(id=9, start_latitude_deg=ORIGIN[0], start_longitude_deg=ORIGIN[1],
                                                                end_latitude_deg=west[0], end_longitude_deg=west[1])]))
    assert answer.accepted and "active from the next GNC step" in answer.message
    graph.run(800, t_start_ms=600, fix=moving_east, **STEADY)
    graph.spin_until(lambda: len(graph.errors) >= 5)
    assert [e.line_id for e in graph.errors[:5]] == [1, 1, 1, 9, 9]
    assert graph.errors[3].cross_track_m == pytest.approx(-1.5, abs=0.01)  # the westbound line has the boat to starboard
    # the viewers hear the new mission on the latched `mission` topic, stamped with the step that took it
    missions: list[MissionMsg] = []
    graph.probe.create_subscription(MissionMsg, "/atlantis/mission", missions.append, LATCHED_QOS)
    graph.spin_until(lambda: missions)
    assert [line.id for line in missions[-1].lines] == [9] and not missions[-1].loop
    assert missions[-1].lines[0].end_longitude_deg == pytest.approx(west[1], abs=1e-12)
    assert missions[-1].header.stamp == graph.errors[3].header.stamp


def test_an_outlier_between_two_paced_fixes_is_counted_and_changes_no_step(graph):
    graph.run(2000, fix=lambda t: moving_east(t, north_m=51.5) if t == 1300 else moving_east(t), **STEADY)
    graph.spin_until(lambda: len(graph.errors) >= 11)
    assert all(e.valid and e.position_source == TrackError.SOURCE_GPS for e in graph.errors)
    assert [e.outliers_rejected for e in graph.errors] == [0] * 7 + [1] * 4  # counted from the step at 1.4 s on
    assert graph.node.guidance.gate.rejected == 1


def test_a_start_mission_beyond_the_limits_is_refused_with_a_clear_error(ros_context):
    far = PLANE.to_geodetic(12_000.0, 0.0)
    with pytest.raises(ValueError, match=r"parameter lines: line 1 is 12.0 km long; the longest accepted is 10 km"):
        LineGuidanceNode(context=ros_context, parameter_overrides=[Parameter("lines", value=[ORIGIN[0], ORIGIN[1], far[0], far[1]])])
    with pytest.raises(ValueError, match=r"parameter lines needs 4 numbers per line .* found 3"):
        LineGuidanceNode(context=ros_context, parameter_overrides=[Parameter("lines", value=[ORIGIN[0], ORIGIN[1], far[0]])])
