"""The can_bridge node in-process on python-can's virtual bus, real rclpy and DDS (issue 4).

The test is the other modules on the bus: it sends frames through the DBC
(and garbage) with its own python-can Bus on the same virtual channel, and
reads the bridge's topics and the frames the bridge sends. On sim time it is
also the simulator: it sends the BusTime frames (and /clock) whose time the
bridge stamps the frames that follow with.
"""

from __future__ import annotations

import itertools
import math
import time

import can
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import NavSatFix, NavSatStatus

from atlantis_can_bridge.core.bus import CAN_ERR_BUSOFF
from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.rudder_frame import CommandCheck, RudderCommandReceiver, stamp_ms
from atlantis_can_bridge.nodes.can_bridge import CanBridgeNode
from atlantis_gnc.ros import COMMAND_QOS, SENSOR_STREAM_QOS, ns_to_stamp, stamp_to_ns
from atlantis_msgs.msg import Heading, RudderAngle, RudderCommand

_channels = itertools.count()
CODEC = CanCodec()
DEEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
RATE_LIMIT = CODEC.signal_range("RudderCommand", "rudder_rate_rad_s")[1]


class Bridge:
    def __init__(self, context, **overrides):
        self.channel = f"bridge_test_{next(_channels)}"
        params = {"interface": "virtual", "channel": self.channel, "diagnostics_period_s": 0.2,
                  "command_timeout_s": 0.5, **overrides}
        self.node = CanBridgeNode(context=context,
                                  parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.bus = can.Bus(interface="virtual", channel=self.channel)
        self.probe = Node("probe", context=context)
        self.headings: list[Heading] = []
        self.rudders: list[RudderAngle] = []
        self.fixes: list[NavSatFix] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.probe.create_subscription(Heading, "/atlantis/heading", self.headings.append, DEEP_QOS)
        self.probe.create_subscription(RudderAngle, "/atlantis/rudder/angle", self.rudders.append, DEEP_QOS)
        self.probe.create_subscription(NavSatFix, "/atlantis/gps/fix", self.fixes.append, SENSOR_STREAM_QOS)
        self.probe.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, COMMAND_QOS)
        self.command_pub = self.probe.create_publisher(RudderCommand, "/atlantis/rudder/command", COMMAND_QOS)
        self.clock_pub = self.probe.create_publisher(Clock, "/clock", 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        if params.get("use_sim_time"):  # no /clock yet: its timers (diagnostics) wait for the simulator
            self.spin_until(lambda: self.command_pub.get_subscription_count() > 0 and self.fixes_matched()
                            and self.clock_pub.get_subscription_count() > 0)
        else:
            self.spin_until(lambda: self.command_pub.get_subscription_count() > 0 and self.fixes_matched() and self.diagnostics)

    def fixes_matched(self) -> bool:
        return self.node.fix_pub.get_subscription_count() > 0

    def bus_time(self, time_ms: int) -> None:
        """What the simulator sends first in each of its steps: BusTime on the bus, and /clock."""
        self.send("BusTime", time_ms=time_ms)
        self.clock_pub.publish(Clock(clock=ns_to_stamp(time_ms * 1_000_000)))

    def spin_until(self, condition, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError("timed out waiting on the bridge")
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def send(self, name, **values):
        frame_id, data = CODEC.encode(name, values)
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

    def bus_frames(self, name, seconds=0.6, *, raw=False):
        """Frames named `name` the bridge sent in the next `seconds` (spinning meanwhile): decoded, or (id, data)."""
        frames, deadline, start = [], time.monotonic() + seconds, time.time()
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)
            frames += self.received(name, start, raw=raw)
        return frames

    def received(self, name, since=0.0, *, raw=False):
        frames = []
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            if msg.arbitration_id == CODEC.frame_id(name) and msg.timestamp >= since:
                frames.append((msg.arbitration_id, bytes(msg.data)) if raw
                              else CODEC.decode(msg.arbitration_id, bytes(msg.data)).signals)
        return frames

    def command(self, rate, mode=RudderCommand.MODE_CONTROL, age_s=0.0, stamp_ns=None):
        msg = RudderCommand(mode=mode, rudder_rate_rad_s=rate)
        if stamp_ns is None:
            stamp_ns = self.node.get_clock().now().nanoseconds - round(age_s * 1e9)
        msg.header.stamp = ns_to_stamp(stamp_ns)
        self.command_pub.publish(msg)

    def status(self, name):
        self.diagnostics.clear()
        self.spin_until(lambda: self.diagnostics)
        status = next(s for s in self.diagnostics[-1].status if s.name == f"can_bridge: {name}")
        return status, {kv.key: kv.value for kv in status.values}

    def close(self):
        self.bus.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def bridge(ros_context):
    b = Bridge(ros_context)
    yield b
    b.close()


def test_frames_become_topics_stamped_with_the_frame_time(bridge):
    before_ns = time.time_ns()
    bridge.send("Heading", yaw_rad=1.2345, yaw_rate_rad_s=-0.05)
    bridge.send("RudderAngle", angle_rad=-0.1)
    bridge.spin_until(lambda: bridge.headings and bridge.rudders)
    after_ns = bridge.node.get_clock().now().nanoseconds
    h = bridge.headings[0]
    assert h.yaw_rad == pytest.approx(1.2345, abs=1e-4) and h.yaw_rate_rad_s == pytest.approx(-0.05, abs=1e-4)
    assert bridge.rudders[0].angle_rad == pytest.approx(-0.1, abs=1e-4)
    # the frame's receive time (python-can's timestamp), off sim time: between the send and the reception
    assert before_ns <= stamp_to_ns(h.header.stamp) <= stamp_to_ns(bridge.rudders[0].header.stamp) <= after_ns


@pytest.fixture
def sim_bridge(ros_context):
    b = Bridge(ros_context, use_sim_time=True)
    yield b
    b.close()


def test_on_sim_time_frames_are_stamped_with_the_bus_time_and_dropped_before_the_first(sim_bridge):
    b = sim_bridge
    assert b.node.bus_time_stamps
    b.send("Heading", yaw_rad=0.1, yaw_rate_rad_s=0.0)  # before any BusTime: no stamp to give it
    b.spin_until(lambda: b.node.frames_before_bus_time == 1)
    b.bus_time(123_450)
    b.send("Heading", yaw_rad=0.2, yaw_rate_rad_s=0.0)
    b.send("RudderAngle", angle_rad=0.05)
    b.bus_time(123_460)
    b.send("Heading", yaw_rad=0.3, yaw_rate_rad_s=0.0)
    b.spin_until(lambda: len(b.headings) >= 2 and b.rudders)
    assert [round(h.yaw_rad, 4) for h in b.headings] == [0.2, 0.3]  # the first was dropped
    assert [stamp_to_ns(h.header.stamp) for h in b.headings] == [123_450_000_000, 123_460_000_000]
    assert stamp_to_ns(b.rudders[0].header.stamp) == 123_450_000_000
    b.bus_time(124_000)  # /clock moves on: the diagnostics timer (sim time) fires
    b.spin_until(lambda: b.node.bus_time_ns == 124_000_000_000)
    b.diagnostics.clear()
    b.bus_time(125_000)
    b.spin_until(lambda: b.diagnostics)
    status = next(s for s in b.diagnostics[-1].status if s.name == "can_bridge: bus")
    values = {kv.key: kv.value for kv in status.values}
    assert values["stamps"] == "bus_time" and values["frames_before_bus_time"] == "1"


def test_an_extended_id_frame_with_the_bus_time_id_does_not_move_the_bus_time(sim_bridge):
    b = sim_bridge
    b.bus_time(1_000)
    b.spin_until(lambda: b.node.bus_time_ns == 1_000_000_000)
    _, data = CODEC.encode("BusTime", {"time_ms": 999_000})
    b.bus.send(can.Message(arbitration_id=CODEC.frame_id("BusTime"), data=data, is_extended_id=True))
    b.send("Heading", yaw_rad=0.1, yaw_rate_rad_s=0.0)
    b.spin_until(lambda: b.headings)
    assert stamp_to_ns(b.headings[-1].header.stamp) == 1_000_000_000


def test_a_fix_is_published_with_its_own_epochs_status(sim_bridge):
    b = sim_bridge
    position = {"latitude_deg": 36.8, "longitude_deg": -121.8}
    velocity = {"velocity_east_mps": 2.0, "velocity_north_mps": 0.0, "satellites": 9, "counter": 0}
    b.bus_time(10_000)
    b.send("GPS_Position", **position)
    b.spin_until(lambda: b.node.pending_fix is not None)
    assert b.fixes == []  # held until its velocity frame brings the status
    b.send("GPS_Velocity", fix_status=2, **velocity)
    b.bus_time(10_100)
    b.send("GPS_Position", **position)
    b.send("GPS_Velocity", fix_status=1, **velocity)
    b.bus_time(10_200)
    b.send("GPS_Position", **position)  # its velocity frame never comes
    b.bus_time(10_300)
    b.send("GPS_Position", **position)
    b.send("GPS_Velocity", fix_status=0, **velocity)
    b.bus_time(10_400)
    b.send("GPS_Position", **position)
    b.bus_time(10_460)  # more than half a GPS cycle later: another epoch's velocity
    b.send("GPS_Velocity", fix_status=2, **velocity)
    b.spin_until(lambda: len(b.fixes) >= 5)
    assert [stamp_to_ns(f.header.stamp) // 1_000_000 for f in b.fixes] == [10_000, 10_100, 10_200, 10_300, 10_400]
    assert [f.status.status for f in b.fixes] == [NavSatStatus.STATUS_GBAS_FIX, NavSatStatus.STATUS_FIX,
                                                  NavSatStatus.STATUS_NO_FIX, NavSatStatus.STATUS_NO_FIX,
                                                  NavSatStatus.STATUS_NO_FIX]
    assert b.fixes[0].latitude == pytest.approx(36.8, abs=1e-7)


def test_on_sim_time_a_command_frame_carries_its_measurements_stamp_and_a_valid_checksum(sim_bridge):
    b = sim_bridge
    b.command(0.1, stamp_ns=5_000_000_000)  # before the first BusTime: the bridge has no time to check it by
    b.spin_until(lambda: b.node.gate.rejected["clock_not_started"] == 1)
    receiver = RudderCommandReceiver(CODEC)
    fix_ms = [70_000, 70_200, 70_400]
    frames = []
    for t_ms, rate in zip(fix_ms, (0.1, -0.2, 0.05), strict=True):
        b.bus_time(t_ms)
        b.spin_until(lambda t_ms=t_ms: b.node.bus_time_ns == t_ms * 1_000_000)
        b.command(rate, stamp_ns=t_ms * 1_000_000)  # stamped with the fix it answers
        expected_ms = stamp_ms(t_ms * 1_000_000)
        b.spin_until(lambda s=expected_ms: frames.extend(b.received("RudderCommand", raw=True)) or
                     any(CODEC.decode(*f).signals["mode"] == RudderCommand.MODE_CONTROL
                         and CODEC.decode(*f).signals["stamp_ms"] == s for f in frames))
    control = []
    for frame_id, data in frames:
        assert len(data) == 8
        verdict, signals = receiver.check(frame_id, data)
        assert verdict is CommandCheck.VALID
        if signals["mode"] == RudderCommand.MODE_CONTROL:
            control.append((signals["stamp_ms"], round(signals["rudder_rate_rad_s"], 4)))
    assert control == [(t % 65536, r) for t, r in zip(fix_ms, (0.1, -0.2, 0.05), strict=True)]
    assert receiver.counter_jumps == 0 and receiver.refused_repeated == 0  # one counter step per frame sent


def test_command_frames_are_8_bytes_with_the_stamp_a_counter_and_a_checksum_the_actuator_accepts(bridge):
    receiver = RudderCommandReceiver(CODEC)
    bridge.received("RudderCommand")  # what was sent before the test (safe holds) is not looked at
    frames, sent = [], []
    base_ns = bridge.node.get_clock().now().nanoseconds
    for k in range(3):
        stamp_ns = base_ns - (3 - k) * 50_000_000  # distinct ms stamps, within command_max_age_s
        expected_ms = stamp_ms(stamp_ns)
        sent.append((expected_ms, 0.05 * (k + 1)))
        bridge.command(0.05 * (k + 1), stamp_ns=stamp_ns)
        bridge.spin_until(lambda s=expected_ms: frames.extend(bridge.received("RudderCommand", raw=True))
                          or any(CODEC.decode(*f).signals["stamp_ms"] == s for f in frames))
    control = []
    for frame_id, data in frames:
        assert len(data) == 8
        verdict, signals = receiver.check(frame_id, data)
        assert verdict is CommandCheck.VALID
        if signals["mode"] == RudderCommand.MODE_CONTROL:
            control.append((signals["stamp_ms"], signals["rudder_rate_rad_s"]))
    assert [c[0] for c in control] == [s[0] for s in sent]
    assert [c[1] for c in control] == pytest.approx([s[1] for s in sent], abs=1e-4)
    assert receiver.counter_jumps == 0  # consecutive counters, the first frame seen aside


def test_rudder_commands_are_clamped_and_garbage_is_not_sent(bridge):
    bridge.command(0.1)
    frames = [f for f in bridge.bus_frames("RudderCommand", 0.3) if f["mode"] == RudderCommand.MODE_CONTROL]
    assert [f["rudder_rate_rad_s"] for f in frames] == [pytest.approx(0.1, abs=1e-4)]
    bridge.command(5.0)
    frames = [f for f in bridge.bus_frames("RudderCommand", 0.3) if f["mode"] == RudderCommand.MODE_CONTROL]
    assert [f["rudder_rate_rad_s"] for f in frames] == [pytest.approx(RATE_LIMIT)]
    for bad in (math.nan, math.inf):
        bridge.command(bad)
    bridge.command(0.2, age_s=5.0)
    bridge.command(0.2, mode=7)
    frames = bridge.bus_frames("RudderCommand", 0.3)
    assert all(f["rudder_rate_rad_s"] in (pytest.approx(RATE_LIMIT), 0.0) for f in frames)
    _, values = bridge.status("rudder command")
    assert int(values["rejected_non_finite"]) == 2
    assert int(values["rejected_stale"]) == 1 and int(values["rejected_unknown_mode"]) == 1
    assert int(values["clamped"]) == 1


def test_without_valid_commands_the_bridge_holds_the_rudder_and_says_so(bridge):
    bridge.command(0.2)
    bridge.spin_for(0.8)
    frames = bridge.bus_frames("RudderCommand", 0.5)
    assert frames and all(f["mode"] == RudderCommand.MODE_HOLD and f["rudder_rate_rad_s"] == 0.0 for f in frames)
    status, values = bridge.status("rudder command")
    assert status.message.startswith("SAFE COMMAND") and values["safe_hold"] == "True"


def test_a_frozen_heartbeat_and_a_silent_module_are_reported(bridge):
    for _ in range(4):
        bridge.send("Heartbeat_HULL_SPEED", counter=17, status=0)
        bridge.send("HullSpeed", speed_mps=2.0)
    status, values = bridge.status("HULL_SPEED")
    assert values["heartbeat_frozen"] == "True" and "heartbeat counter frozen at 17" in status.message
    bridge.spin_for(0.2)
    status, _ = bridge.status("HULL_SPEED")
    assert status.level == bytes([3]) and "stale" in status.message
    status, _ = bridge.status("GPS")
    assert status.level == bytes([3]) and status.message == "no frames yet"


def test_bus_off_is_reported_and_the_bus_reopened(bridge):
    bridge.bus.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))
    bridge.spin_until(lambda: bridge.node.bus_monitor.reconnects >= 1)
    _, values = bridge.status("bus")
    assert values["state"] == "active" and int(values["bus_errors"]) >= 1 and int(values["error_frames"]) == 1
    bridge.send("Heading", yaw_rad=0.5, yaw_rate_rad_s=0.0)
    bridge.spin_until(lambda: bridge.headings)
    assert bridge.headings[-1].yaw_rad == pytest.approx(0.5, abs=1e-4)


def test_fuzzed_frames_never_stop_the_bridge_nor_reach_a_topic(bridge):
    rng = np.random.default_rng(2024)
    ids = [CODEC.frame_id(n) for n in CODEC.message_names]
    valid_headings = 0
    for i in range(3000):
        if i % 10 == 0:
            yaw = float(rng.uniform(-3.0, 3.0))
            bridge.send("Heading", yaw_rad=yaw, yaw_rate_rad_s=0.0)
            valid_headings += 1
            continue
        frame_id = int(rng.choice(ids)) if rng.random() < 0.7 else int(rng.integers(0, 0x800))
        dlc = int(rng.integers(0, 9))
        bridge.bus.send(can.Message(arbitration_id=frame_id, data=rng.integers(0, 256, dlc, dtype=np.uint8).tobytes(),
                                    is_extended_id=bool(rng.random() < 0.05)))
        if i % 200 == 0:
            bridge.command(float(rng.choice([math.nan, 0.1, -9.0, math.inf])), mode=int(rng.integers(0, 4)))
            bridge.executor.spin_once(timeout_sec=0.0)
    commands = bridge.bus_frames("RudderCommand", 1.0)
    bridge.spin_until(lambda: len(bridge.headings) >= valid_headings, timeout_s=10.0)
    for h in bridge.headings:
        assert math.isfinite(h.yaw_rad) and abs(h.yaw_rad) <= 3.1416
    for r in bridge.rudders:
        assert math.isfinite(r.angle_rad) and abs(r.angle_rad) <= 0.6
    assert commands and all(abs(c["rudder_rate_rad_s"]) <= RATE_LIMIT + 1e-9 and c["mode"] in (0, 1, 2) for c in commands)
    _, bus = bridge.status("bus")
    assert int(bus["unknown_ids"]) > 100
    errors = sum(int(v) for s in bridge.diagnostics[-1].status for kv in s.values if kv.key == "decode_errors"
                 for v in [kv.value])
    assert errors > 100
    assert bridge.node.receiver.is_alive()
