"""plant_sim, identification_pilot and recorder in-process on real rclpy, DDS and python-can's virtual bus."""

from __future__ import annotations

import itertools
import math
from collections import Counter

import can
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.rudder_frame import rudder_command_frame
from atlantis_gnc.core.recording import atlantis_typestore
from atlantis_gnc.nodes.identification_pilot import IdentificationPilotNode
from atlantis_gnc.nodes.recorder import RecorderNode
from atlantis_msgs.msg import RudderCommand, TrackError, TrueState
from atlantis_ros.qos import COMMAND_QOS
from atlantis_ros.stamps import ns_to_stamp, stamp_to_ns
from atlantis_sim.nodes.plant_sim import PlantSimNode
from harness.pytest_plugin import spin_until

CODEC = CanCodec()
_channels = itertools.count()


def make_sim(context, **overrides):
    channel = f"sim_test_{next(_channels)}"
    params = {"channel": channel, "plant.seed": 4, "command_timeout_s": 0.5, **overrides}
    node = PlantSimNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    bus = can.Bus(interface="virtual", channel=channel)
    return node, bus


@pytest.fixture
def sim(ros_context):
    """The plant free-running at 5x the wall clock (the lockstep has its own test)."""
    node, bus = make_sim(ros_context, lockstep=False, speed_factor=5.0)
    probe = Node("probe", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    yield node, bus, probe, executor
    bus.shutdown()
    node.destroy_node()
    probe.destroy_node()


class Commander:
    """The GNC computer's side of the rudder command: 8-byte frames with a rolling counter and the CRC."""

    def __init__(self, bus):
        self.bus, self.counter = bus, 0

    def send(self, rate, *, stamp_ns, mode=RudderCommand.MODE_CONTROL, counter=None):
        self.counter = (self.counter + 1) % 256 if counter is None else counter
        frame_id, data = rudder_command_frame(CODEC, rudder_rate_rad_s=rate, mode=mode, counter=self.counter,
                                              measurement_stamp_ns=stamp_ns)
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        return frame_id, data


def test_plant_sim_sends_each_module_at_its_dbc_cycle_time_and_publishes_clock(sim):
    node, bus, probe, executor = sim
    clocks: list[int] = []
    truths: list[TrueState] = []
    probe.create_subscription(Clock, "/clock", lambda m: clocks.append(stamp_to_ns(m.clock)), 10)
    probe.create_subscription(TrueState, "/atlantis/sim/true_state", truths.append, COMMAND_QOS)
    counts: Counter[str] = Counter()
    bus_times: list[int] = []
    spin_until(executor, lambda: node.plant.state.time_s >= 1.0)
    while (msg := bus.recv(timeout=0.0)) is not None:
        frame = CODEC.decode(msg.arbitration_id, bytes(msg.data))
        counts[frame.name] += 1
        if frame.name == "BusTime":
            bus_times.append(int(frame.signals["time_ms"]))
    seconds = node.plant.state.time_s
    for name in ("BusTime", "Heading", "RudderAngle", "HullSpeed"):
        assert counts[name] == pytest.approx(100 * seconds, abs=3)
    for name in ("GPS_Position", "GPS_Velocity", "ApparentWind", "WingTail"):
        assert counts[name] == pytest.approx(10 * seconds, abs=2)
    assert bus_times[:3] == [0, 10, 20] and all(b - a == 10 for a, b in itertools.pairwise(bus_times))
    assert counts["Heartbeat_GPS"] >= 1 and "RudderCommand" not in counts
    assert clocks and clocks == sorted(clocks) and clocks[-1] > 0.5e9
    assert truths and truths[-1].water_speed_mps == pytest.approx(2.0, abs=0.05)


def test_plant_sim_rudder_follows_command_frames_and_centres_without_them(sim):
    node, bus, _, executor = sim
    gnc = Commander(bus)
    start = node.plant.state.time_s
    while node.plant.state.time_s < start + 0.3:
        gnc.send(0.2, stamp_ns=round(node.plant.state.time_s * 1e9))
        executor.spin_once(timeout_sec=0.01)
    moved = node.plant.state.rudder_angle_rad
    assert moved > 0.03
    assert node.receiver.refused_checksum == 0 and node.receiver.refused_repeated == 0
    spin_until(executor, lambda: node.plant.state.time_s > start + 1.5)
    # no command for longer than its timeout: the actuator centres the rudder on its own, at a bounded rate
    assert 0.0 < node.plant.state.rudder_angle_rad < moved and node.plant.state.rudder_rate_rad_s < 0.0
    assert node.actuator.timed_out and node.actuator.timeouts == 1
    frame_id = CODEC.frame_id("RudderCommand")
    bus.send(can.Message(arbitration_id=frame_id, data=bytes([0xFF, 0x7F, 9, 0]), is_extended_id=False))  # old 4-byte frame
    _, good = rudder_command_frame(CODEC, rudder_rate_rad_s=0.2, mode=0, counter=gnc.counter + 1, measurement_stamp_ns=0)
    bus.send(can.Message(arbitration_id=frame_id, data=good[:7] + bytes([good[7] ^ 0x01]), is_extended_id=False))
    gnc.send(0.2, stamp_ns=0, counter=gnc.counter)  # the last valid frame's counter again
    spin_until(executor, lambda: node.receiver.refused_undecodable == 1 and node.receiver.refused_checksum == 1
               and node.receiver.refused_repeated == 1)
    executor.spin_once(timeout_sec=0.01)
    assert node.plant.state.rudder_rate_rad_s <= 0.0 and node.actuator.timed_out  # none acted: still centring
    assert node.actuator.refused == 3


def test_in_lockstep_the_plant_waits_for_the_command_that_answers_each_paced_fix(ros_context):
    node, bus = make_sim(ros_context, lockstep=True, lockstep_resend_s=60.0, command_latency_s=0.02)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    gnc = Commander(bus)
    try:
        spin_until(executor, lambda: node.blocking_fix() is not None)
        assert node.blocking_fix().answer_s == 0.0 and node.time_s == pytest.approx(0.02)  # the fix at 0 s, plus the latency
        for _ in range(50):
            executor.spin_once(timeout_sec=0.0)
        assert node.time_s == pytest.approx(0.02)  # however long it waits, sim time does not move on
        gnc.send(0.3, stamp_ns=500_000_000)  # a command for another fix: not the one it waits for
        spin_until(executor, lambda: node.stats.unmatched_commands == 1)
        assert node.time_s == pytest.approx(0.02) and node.actuator.rate_rad_s == 0.0
        gnc.send(0.2, stamp_ns=0)  # the answer to the fix at 0 s
        spin_until(executor, lambda: node.blocking_fix() is not None and node.blocking_fix().answer_s > 0.0)
        assert node.blocking_fix().answer_s == pytest.approx(0.2) and node.time_s == pytest.approx(0.22)  # every other fix
        assert node.plant.state.rudder_rate_rad_s == pytest.approx(0.2)
        # applied at exactly fix + latency: 0.2 s of slewing at 0.2 rad/s by now (rate limits aside)
        assert node.plant.state.rudder_angle_rad == pytest.approx(0.2 * 0.2, abs=2e-3)
        gnc.send(-0.1, stamp_ns=200_000_000)
        spin_until(executor, lambda: node.blocking_fix() is not None and node.blocking_fix().answer_s > 0.3)
        assert node.time_s == pytest.approx(0.42) and node.plant.state.rudder_rate_rad_s == pytest.approx(-0.1)
        assert node.stats.gnc_steps == 3 and node.stats.timeouts == 0
        assert node.receiver.accepted == 3 and node.receiver.counter_jumps == 0
    finally:
        bus.shutdown()
        node.destroy_node()


def test_pilot_answers_each_track_error_with_an_open_loop_command_and_holds_on_invalid(ros_context):
    pilot = IdentificationPilotNode(context=ros_context, parameter_overrides=[Parameter("seed", value=3)])
    probe = Node("probe", context=ros_context)
    commands: list[RudderCommand] = []
    probe.create_subscription(RudderCommand, "/atlantis/rudder/command", commands.append, COMMAND_QOS)
    pub = probe.create_publisher(TrackError, "/atlantis/track_error", COMMAND_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(pilot)
    executor.add_node(probe)
    spin_until(executor, lambda: pub.get_subscription_count() > 0 and pilot.command_pub.get_subscription_count() > 0)
    for k in range(20):
        msg = TrackError(valid=k != 10, phase=TrackError.PHASE_TRACKING, cross_track_m=0.5,
                         azimuth_error_rad=0.1 if k != 11 else math.nan, rudder_angle_rad=0.0)
        msg.header.stamp.sec = k
        pub.publish(msg)
        spin_until(executor, lambda n=k: len(commands) > n)
    assert [c.header.stamp.sec for c in commands] == list(range(20))
    assert {commands[10].mode, commands[11].mode} == {RudderCommand.MODE_HOLD}
    assert commands[10].rudder_rate_rad_s == 0.0
    rates = {round(c.rudder_rate_rad_s / math.radians(25), 9) for c in commands if c.mode == RudderCommand.MODE_OPEN_LOOP}
    assert rates <= {-1.0, 0.0, 1.0} and len(rates) >= 2
    pilot.destroy_node()
    probe.destroy_node()


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recorder_writes_a_bag_any_rosbag2_reader_opens(ros_context, tmp_path, storage):
    bag = tmp_path / "bag"
    recorder = RecorderNode(context=ros_context, parameter_overrides=[
        Parameter("output", value=str(bag)), Parameter("storage", value=storage),
        Parameter("topics", value=["/atlantis/track_error", "/atlantis/rudder/command"]),
        Parameter("discovery_period_s", value=0.05)])
    probe = Node("probe", context=ros_context)
    pub = probe.create_publisher(TrackError, "/atlantis/track_error", COMMAND_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(probe)
    spin_until(executor, lambda: not {"/atlantis/track_error"} & recorder.pending and pub.get_subscription_count() > 0)
    for k in range(50):
        msg = TrackError(line_id=7, cross_track_m=0.01 * k, valid=True)
        msg.header.stamp = ns_to_stamp(1_000_000_000 + k * 200_000_000)  # one GNC step apart, from 1 s
        pub.publish(msg)
        executor.spin_once(timeout_sec=0.01)
    spin_until(executor, lambda: recorder.counts.get("/atlantis/track_error", 0) >= 50)
    recorder.destroy_node()
    probe.destroy_node()
    store = atlantis_typestore()
    with Reader(bag) as reader:
        (connection,) = [c for c in reader.connections if c.topic == "/atlantis/track_error"]
        assert connection.msgtype == "atlantis_msgs/msg/TrackError"
        values = [store.deserialize_cdr(raw, connection.msgtype).cross_track_m for _, _, raw in reader.messages([connection])]
    assert values == pytest.approx([0.01 * k for k in range(50)])


def test_recorder_refuses_an_existing_bag(ros_context, tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(ValueError, match="cannot create the bag"):
        RecorderNode(context=ros_context, parameter_overrides=[Parameter("output", value=str(tmp_path / "bag"))])
