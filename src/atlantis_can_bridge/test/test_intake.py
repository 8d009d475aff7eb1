"""The receive side's decisions (core.intake) and the session's send path (core.session), without ROS or a real bus.

The session is never started (no receive thread): each frame is handed to
FrameIntake.take by the test, each send made by it, with a hand-driven clock.
"""

from __future__ import annotations

import errno
import threading

import can
import pytest

from atlantis_can_bridge.core.accounting import FrameAccountant
from atlantis_can_bridge.core.bus import CAN_ERR_BUSOFF
from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.intake import FrameIntake
from atlantis_can_bridge.core.link import BusLink, LinkConfig, LinkState
from atlantis_can_bridge.core.session import BusSession

CODEC = CanCodec()


class SendBus:
    """Records what is sent; raises `fail` (when set) instead."""

    def __init__(self) -> None:
        self.sent: list[can.Message] = []
        self.fail: BaseException | None = None
        self.closed = False

    def send(self, msg: can.Message, timeout: float) -> None:
        if self.fail is not None:
            raise self.fail
        self.sent.append(msg)

    def shutdown(self) -> None:
        self.closed = True


class Rig:
    def __init__(self, *, bus_time_stamps: bool, open_fails: bool = False) -> None:
        self.now_s = 100.0
        self.buses: list[SendBus] = []
        self.lines: list[tuple[str, str]] = []
        self.open_fails = open_fails
        self.session = BusSession(open_bus=self.open, link=BusLink(LinkConfig(errors_to_reopen=3)), describe="test bus",
                                  receive_timeout_s=0.05, on_frame=lambda msg: None,
                                  report=lambda level, line: self.lines.append((level, line)),
                                  on_death=lambda exc: None, clock=lambda: self.now_s)
        self.accountant = FrameAccountant(CODEC, with_clock=bus_time_stamps)
        self.intake = FrameIntake(codec=CODEC, session=self.session, accountant=self.accountant,
                                  stats_lock=threading.Lock(), bus_time_stamps=bus_time_stamps)

    def open(self) -> SendBus:
        if self.open_fails:
            raise OSError(errno.ENODEV, "no such device")
        self.buses.append(SendBus())
        return self.buses[-1]


def frame(name: str, values: dict[str, float], timestamp_s: float = 0.0) -> can.Message:
    frame_id, data = CODEC.encode(name, values)
    return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, timestamp=timestamp_s)


HEADING = {"yaw_rad": 0.5, "yaw_rate_rad_s": 0.01}


def test_on_bus_time_frames_carry_the_last_bus_time_and_those_before_the_first_are_dropped():
    r = Rig(bus_time_stamps=True)
    clock_reads: list[int] = []

    def clock() -> int:
        clock_reads.append(1)
        return 7

    assert r.intake.take(frame("Heading", HEADING), clock) is None
    assert r.intake.frames_before_bus_time == 1 and r.accountant.bus.frames == 0  # not even counted on the bus
    assert r.intake.take(frame("BusTime", {"time_ms": 2500}), clock) is None  # the clock's frame is not published
    assert r.intake.bus_time_ns == 2_500_000_000
    taken = r.intake.take(frame("Heading", HEADING, timestamp_s=99.0), clock)
    assert taken is not None and taken[0].name == "Heading" and taken[1] == 2_500_000_000
    assert taken[0].signals["yaw_rad"] == pytest.approx(0.5, abs=1e-3)
    assert clock_reads == []  # bus-time stamps never read the node's clock
    bad = frame("BusTime", {"time_ms": 2510})
    bad.data, bad.dlc = bad.data[:1], 1
    assert r.intake.take(bad, clock) is None and r.intake.bus_time_ns == 2_500_000_000  # kept
    assert r.accountant.modules["CLOCK"].health(2.5).errors == {"wrong_dlc": 1}


def test_on_receive_time_a_frame_carries_its_driver_timestamp_else_the_clock():
    r = Rig(bus_time_stamps=False)
    taken = r.intake.take(frame("Heading", HEADING, timestamp_s=12.5), lambda: 7)
    assert taken is not None and taken[1] == 12_500_000_000
    taken = r.intake.take(frame("Heading", HEADING), lambda: 7)
    assert taken is not None and taken[1] == 7
    assert r.intake.take(frame("BusTime", {"time_ms": 1}), lambda: 7) is None and r.intake.bus_time_ns is None
    assert r.intake.frames_before_bus_time == 0


def test_an_error_frame_is_counted_never_published_and_a_frame_clears_the_bus_off():
    r = Rig(bus_time_stamps=False)
    error = can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8))
    assert r.intake.take(error, lambda: 7) is None
    link = r.session.link
    assert link.counts["error_frames"] == 1 and link.counts["bus_off_frames"] == 1 and link.bus_off_since_s == 100.0
    assert r.accountant.bus.frames == 1
    r.intake.take(frame("Heading", HEADING), lambda: 7)
    assert link.bus_off_since_s is None and link.counts["bus_off_cleared"] == 1


def test_a_send_goes_out_on_the_bus_opened_for_it():
    r = Rig(bus_time_stamps=False)
    assert r.session.send("Heartbeat_GNC", 0x708, b"\x01\x00", timeout_s=0.01)
    (msg,) = r.buses[0].sent
    assert msg.arbitration_id == 0x708 and bytes(msg.data) == b"\x01\x00" and not msg.is_extended_id
    assert r.session.link.state is LinkState.ACTIVE and ("info", "test bus: bus open") in r.lines


def test_without_a_bus_a_send_is_counted_as_bus_closed():
    r = Rig(bus_time_stamps=False, open_fails=True)
    assert not r.session.send("Heartbeat_GNC", 0x708, b"\x01\x00", timeout_s=0.01)
    assert r.session.link.counts["send_bus_closed"] == 1 and r.lines[0][0] == "warning"


def test_failed_sends_are_counted_and_only_an_interface_down_reopens():
    r = Rig(bus_time_stamps=False)
    r.session.send("RudderCommand", 0x200, bytes(8), timeout_s=0.01)
    bus = r.buses[0]
    bus.fail = can.CanOperationError("no ACK")
    for _ in range(5):
        assert not r.session.send("RudderCommand", 0x200, bytes(8), timeout_s=0.01)
    assert r.session.link.counts["send_can_error"] == 5 and not bus.closed
    assert [level for level, line in r.lines if "send of RudderCommand failed" in line] == ["error"]  # said once
    bus.fail = OSError(errno.ENETDOWN, "network is down")
    for _ in range(3):
        r.session.send("RudderCommand", 0x200, bytes(8), timeout_s=0.01)
    assert bus.closed and r.session.bus is None
    assert r.lines[-1][0] == "error" and "send failed 3 times in a row with the interface down" in r.lines[-1][1]
    snapshot = r.session.link_snapshot()
    assert snapshot.counts["send_interface_down"] == 3 and snapshot.state is not LinkState.ACTIVE


def test_a_handler_failure_is_counted_and_said_the_first_time():
    r = Rig(bus_time_stamps=False)
    r.session.handler_failed(ValueError("bad"), "building RudderCommand")
    r.session.handler_failed(ValueError("worse"), "building RudderCommand")
    assert r.session.link.counts["handler_ValueError"] == 2
    assert len(r.lines) == 1 and r.lines[0][0] == "error" and "building RudderCommand" in r.lines[0][1]
