"""The can_bridge node in-process on python-can's virtual bus, real rclpy and DDS (issue 4).

The test is the other modules on the bus: it sends frames through the DBC
(and garbage) with its own python-can Bus on the same virtual channel, and
reads the bridge's topics and the frames the bridge sends.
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

from atlantis_can_bridge.core.bus import CAN_ERR_BUSOFF
from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.nodes.can_bridge import CanBridgeNode
from atlantis_gnc.ros import COMMAND_QOS, stamp_to_ns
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
        self.diagnostics: list[DiagnosticArray] = []
        self.probe.create_subscription(Heading, "/atlantis/heading", self.headings.append, DEEP_QOS)
        self.probe.create_subscription(RudderAngle, "/atlantis/rudder/angle", self.rudders.append, DEEP_QOS)
        self.probe.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, COMMAND_QOS)
        self.command_pub = self.probe.create_publisher(RudderCommand, "/atlantis/rudder/command", COMMAND_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.spin_until(lambda: self.command_pub.get_subscription_count() > 0 and self.diagnostics)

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

    def bus_frames(self, name, seconds=0.6):
        """Frames named `name` the bridge sent in the next `seconds` (spinning meanwhile)."""
        frames, deadline, start = [], time.monotonic() + seconds, time.time()
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)
            while (msg := self.bus.recv(timeout=0.0)) is not None:
                if msg.arbitration_id == CODEC.frame_id(name) and msg.timestamp >= start:
                    frames.append(CODEC.decode(msg.arbitration_id, bytes(msg.data)).signals)
        return frames

    def command(self, rate, mode=RudderCommand.MODE_CONTROL, age_s=0.0):
        msg = RudderCommand(mode=mode, rudder_rate_rad_s=rate)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.node.get_clock().now().nanoseconds - round(age_s * 1e9), 10**9)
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
    sent_ns = bridge.node.get_clock().now().nanoseconds
    bridge.send("Heading", yaw_rad=1.2345, yaw_rate_rad_s=-0.05)
    bridge.send("RudderAngle", angle_rad=-0.1)
    bridge.spin_until(lambda: bridge.headings and bridge.rudders)
    h = bridge.headings[0]
    assert h.yaw_rad == pytest.approx(1.2345, abs=1e-4) and h.yaw_rate_rad_s == pytest.approx(-0.05, abs=1e-4)
    assert bridge.rudders[0].angle_rad == pytest.approx(-0.1, abs=1e-4)
    assert 0 <= stamp_to_ns(h.header.stamp) - sent_ns < 0.5e9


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
