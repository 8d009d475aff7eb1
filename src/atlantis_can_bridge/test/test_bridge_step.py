"""The bridge's command side without ROS (core.bridge_step, core.transmit, core.bridge_clock): frames, timers, lines."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from atlantis_can_bridge.core.bridge_clock import (
    BridgeTime,
    StampPolicy,
    decode_bus_time_ns,
    own_stamp_offset_ns,
    receive_stamp_ns,
    uses_bus_time,
)
from atlantis_can_bridge.core.bridge_step import (
    DEADLINE_TOLERANCE_S,
    BridgeStep,
    BridgeTimer,
    Outcome,
    centring_law,
)
from atlantis_can_bridge.core.centring import CentringLaw
from atlantis_can_bridge.core.command_gate import CommandMode
from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.monitor import Level
from atlantis_can_bridge.core.rudder_frame import RUDDER_COMMAND, frame_checksum, stamp_ms
from atlantis_can_bridge.core.transmit import Transmitter
from atlantis_can_bridge.core.wing_frame import WING_COMMAND, WingMode

CODEC = CanCodec()
TIMEOUT_S = 0.3
LAW = CentringLaw(time_constant_s=1.0, rate_max_rad_s=0.1745, deadband_rad=0.0175, angle_max_age_s=0.1)
HEARTBEAT = "Heartbeat_GNC"


@dataclass
class Sent:
    name: str
    signals: dict[str, float]
    data: bytes


@dataclass
class Rig:
    """A BridgeStep on bus-time stamps with a recording bus, timers and log."""

    fail_sends: bool = False
    frames: list[Sent] = field(default_factory=list)
    timers: list[tuple[str, BridgeTimer, int | None]] = field(default_factory=list)
    lines: list[tuple[str, str]] = field(default_factory=list)
    build_errors: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.transmitter = Transmitter(send=self.send, on_build_error=lambda exc, where: self.build_errors.append(where))
        self.policy = StampPolicy(bus_time_stamps=True, use_sim_time=True, own_stamp_offset_ns=own_stamp_offset_ns(CODEC))
        self.step = BridgeStep(codec=CODEC, policy=self.policy, command_timeout_s=TIMEOUT_S, command_max_age_s=1.0,
                               centring=LAW, transmitter=self.transmitter, timers=self,
                               report=lambda level, line: self.lines.append((level, line)))

    def send(self, name: str, frame_id: int, data: bytes) -> bool:
        if self.fail_sends:
            return False
        self.frames.append(Sent(name, dict(CODEC.decode(frame_id, data).signals), data))
        return True

    def reset(self, timer: BridgeTimer, period_ns: int | None = None) -> None:
        self.timers.append(("reset", timer, period_ns))

    def cancel(self, timer: BridgeTimer, period_ns: int | None = None) -> None:
        self.timers.append(("cancel", timer, period_ns))

    def take(self) -> tuple[list[Sent], list[tuple[str, BridgeTimer, int | None]]]:
        """The frames sent and timer moves since the last take."""
        frames, timers = self.frames, self.timers
        self.frames, self.timers = [], []
        return frames, timers

    def command(self, rate: float, t_ms: int, mode: int = CommandMode.CONTROL, stamp_ms_: int | None = None) -> Outcome:
        stamp_ns = (t_ms if stamp_ms_ is None else stamp_ms_) * 1_000_000
        return self.step.rudder_command(rate, mode, stamp_ns, at(t_ms))


def at(t_ms: int, clock_ms: int | None = None) -> BridgeTime:
    """The clocks at bus time `t_ms` (the node's clock the same unless given)."""
    return BridgeTime((t_ms if clock_ms is None else clock_ms) * 1_000_000, t_ms * 1_000_000)


def names(frames: list[Sent]) -> list[str]:
    return [f.name for f in frames]


def test_a_valid_command_rearms_the_deadlines_and_goes_out_with_its_stamp_after_the_first_wing_cycle():
    r = Rig()
    assert r.command(0.1, 1000) is Outcome.TAKEN
    frames, timers = r.take()
    assert names(frames) == [WING_COMMAND, RUDDER_COMMAND]  # the first command is the wing cycle's first point
    rudder = frames[1].signals
    assert rudder["rudder_rate_rad_s"] == pytest.approx(0.1, abs=1e-4) and rudder["mode"] == CommandMode.CONTROL
    assert rudder["stamp_ms"] == stamp_ms(1_000_000_000) and rudder["counter"] == 1
    assert frames[1].data[7] == frame_checksum(CODEC.frame_id(RUDDER_COMMAND), frames[1].data, 7)
    assert frames[0].signals["mode"] == WingMode.TRIM
    assert timers == [("reset", BridgeTimer.COMMAND_DEADLINE, round(TIMEOUT_S * 1e9)),
                      ("reset", BridgeTimer.FEATHER_DEADLINE, None)]
    assert r.step.feather_armed_ns == 1_000_000_000
    r.command(0.1, 1200)
    assert names(r.take()[0]) == [RUDDER_COMMAND]  # the wing's next cycle point is 2 s


def test_before_the_clock_starts_commands_are_refused_and_the_deadlines_wait():
    r = Rig()
    before = BridgeTime(5_000_000, None)  # no BusTime frame yet
    assert r.step.rudder_command(0.1, 0, 0, before) is Outcome.BEFORE_CLOCK
    assert r.step.wing_command(1, 0, "", before) is Outcome.BEFORE_CLOCK
    r.step.command_deadline(before)
    r.step.feather_deadline(before)
    assert r.take() == ([], []) and r.step.gate.rejected["clock_not_started"] == 1
    assert r.step.wing_gate.rejected["clock_not_started"] == 1 and not r.step.command_loss


def test_the_deadline_sends_mode_safe_at_the_centring_rate_of_the_latest_angle_then_every_cycle():
    r = Rig()
    r.command(0.1, 1000)
    r.take()
    r.step.rudder_angles.add(1.25, 0.2)  # 0.2 rad to port, measured 50 ms before the deadline
    r.step.command_deadline(at(1300))
    frames, timers = r.take()
    assert names(frames) == [RUDDER_COMMAND, WING_COMMAND]  # the safe frame, then the wing's cycle from its timer
    safe = frames[0].signals
    assert safe["mode"] == CommandMode.SAFE and safe["rudder_rate_rad_s"] == pytest.approx(-0.1745, abs=1e-4)
    assert safe["stamp_ms"] == stamp_ms(1_300_000_000 + own_stamp_offset_ns(CODEC))  # its own stamp, mid-step
    assert safe["counter"] == 2  # the rolling counter goes on from the last command's
    assert timers == [("cancel", BridgeTimer.COMMAND_DEADLINE, round(TIMEOUT_S * 1e9)),
                      ("reset", BridgeTimer.SAFE_CYCLE, None), ("reset", BridgeTimer.WING_CYCLE, None)]
    assert r.step.command_loss and r.step.failsafe()[0] == "command_loss"
    assert r.lines[-1][0] == "warning" and "COMMAND_LOSS" in r.lines[-1][1] and "0.30 s" in r.lines[-1][1]
    r.step.rudder_angles.add(1.49, 0.1)
    r.step.safe_cycle(at(1500))
    (frame,), _ = r.take()
    assert frame.signals["mode"] == CommandMode.SAFE and frame.signals["counter"] == 3
    assert frame.signals["rudder_rate_rad_s"] == pytest.approx(-0.1, abs=1e-4)  # -angle / tau
    r.step.safe_cycle(at(1700))  # the angle is now 0.21 s old: rate 0
    (frame,), _ = r.take()
    assert frame.signals["rudder_rate_rad_s"] == 0.0 and r.step.gate.safe_sent == 3


def test_a_deadline_that_fires_early_waits_out_the_rest_on_the_bus_time():
    r = Rig()
    r.command(0.1, 1000)
    r.take()
    r.step.command_deadline(at(1250))  # the node's clock ran ahead of the bus time by 50 ms
    assert r.take() == ([], [("reset", BridgeTimer.COMMAND_DEADLINE, 50_000_000)]) and not r.step.command_loss
    early_ns = round((1.3 - DEADLINE_TOLERANCE_S / 2) * 1e9)
    r.step.command_deadline(BridgeTime(early_ns, early_ns))  # within the tolerance of the deadline: reached
    assert r.step.command_loss


def test_a_valid_command_after_the_loss_ends_it_and_brings_the_commanded_wing_back_at_once():
    r = Rig()
    r.command(0.1, 1000)
    r.step.command_deadline(at(1300))
    r.step.feather_deadline(at(6000))
    frames, timers = r.take()
    assert [f.signals["mode"] for f in frames if f.name == WING_COMMAND] == [WingMode.TRIM, WingMode.TRIM,
                                                                             WingMode.FEATHER]
    assert ("cancel", BridgeTimer.FEATHER_DEADLINE, None) in timers and r.step.wing_gate.loss_feathered
    assert "no valid rudder command for 5.00 s" in r.lines[-2][1]
    r.step.safe_cycle(at(6100))
    r.take()
    assert r.command(0.05, 6200) is Outcome.TAKEN
    frames, timers = r.take()
    assert names(frames) == [WING_COMMAND, WING_COMMAND, RUDDER_COMMAND]  # back to TRIM, then the cycle point
    assert [f.signals["mode"] for f in frames[:2]] == [WingMode.TRIM, WingMode.TRIM]
    assert frames[2].signals["mode"] == CommandMode.CONTROL and frames[2].signals["stamp_ms"] == 6200
    assert ("cancel", BridgeTimer.SAFE_CYCLE, None) in timers and not r.step.command_loss
    assert ("info", "failsafe cleared: valid commands again after 4.90 s") in r.lines
    r.step.safe_cycle(at(6300))  # a safe cycle already queued stops itself
    assert r.take() == ([], [("cancel", BridgeTimer.SAFE_CYCLE, None)])
    assert r.step.failsafe() == ("none", "")


def test_the_feather_deadline_armed_before_sim_time_counts_from_the_first_clock():
    r = Rig()
    r.step.arm(BridgeTime(0, None))  # the timers were made before the first /clock
    r.step.feather_deadline(at(5000))
    assert r.take() == ([], [("reset", BridgeTimer.FEATHER_DEADLINE, None)])
    assert r.step.feather_armed_ns == 5_000_000_000 and not r.step.wing_gate.loss_feathered
    r.step.feather_deadline(at(10000))
    (frame,), _ = r.take()
    assert frame.name == WING_COMMAND and frame.signals["mode"] == WingMode.FEATHER
    assert r.step.wing_gate.reason.endswith("no valid rudder command yet")


def test_refused_commands_are_counted_and_send_nothing():
    r = Rig()
    assert r.command(math.nan, 1000) is Outcome.REFUSED
    assert r.command(0.1, 1000, mode=9) is Outcome.REFUSED
    assert r.command(0.1, 3000, stamp_ms_=1000) is Outcome.REFUSED  # 2 s old
    assert r.step.wing_command(7, 3_000_000_000, "", at(3000)) is Outcome.REFUSED
    assert r.take() == ([], []) and dict(r.step.gate.rejected) == {"non_finite": 1, "unknown_mode": 1, "stale": 1}
    assert dict(r.step.wing_gate.rejected) == {"unknown_mode": 1}
    assert not r.step.commands_flow
    assert r.step.rudder_report(3.0).level is Level.WARN  # refusals since the last report
    assert r.step.rejected_reported == 3 and r.step.rudder_report(3.0).level is Level.OK


def test_a_commanded_mode_safe_goes_at_the_centring_rate_of_the_angle_at_its_stamp():
    r = Rig()
    r.step.rudder_angles.add(0.9, -0.1)
    r.step.rudder_angles.add(0.95, 0.3)  # newer than the command's stamp: not used
    assert r.command(0.0, 950, mode=CommandMode.SAFE, stamp_ms_=900) is Outcome.TAKEN
    frames, _ = r.take()
    assert frames[-1].signals["mode"] == CommandMode.SAFE and frames[-1].signals["stamp_ms"] == 900
    assert frames[-1].signals["rudder_rate_rad_s"] == pytest.approx(0.1, abs=1e-4)
    assert r.lines[-1][0] == "info" and r.lines[-1][1].startswith("SAFE commanded by the GNC")
    assert r.step.failsafe()[0] == "commanded_safe"


def test_a_wing_change_waits_for_the_next_rudder_command_while_commands_flow():
    r = Rig()
    r.command(0.1, 1000)
    r.take()
    assert r.step.wing_command(WingMode.FEATHER, 1_000_000_000, "centred", at(1010)) is Outcome.TAKEN
    assert r.take() == ([], [])
    r.command(0.1, 1000)  # the same command again (a lockstep resend): not stamped after the change
    assert names(r.take()[0]) == [RUDDER_COMMAND]
    r.command(0.1, 1200)
    frames, _ = r.take()
    assert names(frames) == [WING_COMMAND, RUDDER_COMMAND] and frames[0].signals["mode"] == WingMode.FEATHER
    r.step.wing_cycle_timer()  # commands flow: the cycle goes with them
    assert r.take() == ([], [])


def test_without_commands_a_wing_change_goes_at_once_and_the_timer_sends_the_cycle():
    r = Rig()
    assert r.step.wing_command(WingMode.FEATHER, 1_000_000_000, "", at(1000)) is Outcome.TAKEN
    frames, timers = r.take()
    assert names(frames) == [WING_COMMAND] and timers == [("reset", BridgeTimer.WING_CYCLE, None)]
    r.step.wing_command(WingMode.FEATHER, 1_100_000_000, "", at(1100))  # no change: nothing
    assert r.take() == ([], [])
    r.step.wing_cycle_timer()
    (frame,), _ = r.take()
    assert frame.signals["mode"] == WingMode.FEATHER and frame.signals["counter"] == 2


def test_rolling_counters_wrap_per_frame_and_advance_on_a_failed_send():
    r = Rig()
    for _ in range(256):
        r.step.heartbeat()
    frames, _ = r.take()
    assert [f.signals["counter"] for f in frames[:2]] == [1, 2] and frames[-1].signals["counter"] == 0  # 256 mod 256
    r.fail_sends = True
    r.step.heartbeat()
    r.fail_sends = False
    r.step.heartbeat()
    (frame,), _ = r.take()
    assert frame.signals["counter"] == 2  # the failed one took counter 1
    assert r.transmitter.record(HEARTBEAT).frames == 257 and r.transmitter.record(HEARTBEAT).failures == 1
    assert r.transmitter.counters[RUDDER_COMMAND] == 0  # each frame has its own counter


def test_a_wing_frame_that_fails_to_go_is_sent_again_on_the_next_change_check():
    r = Rig(fail_sends=True)
    r.step.arm(at(1000))
    r.step.wing_command(WingMode.FEATHER, 1_000_000_000, "", at(1000))
    assert r.step.wing_sent_mode is None and r.transmitter.failures[WING_COMMAND] == 1
    r.fail_sends = False
    r.step.feather_deadline(at(7000))  # the mode is still not the one sent: it goes
    frames, _ = r.take()
    assert names(frames) == [WING_COMMAND] and r.step.wing_sent_mode is WingMode.FEATHER


def test_a_frame_that_cannot_be_built_is_counted_and_reported():
    r = Rig()
    sent = r.transmitter.send_counted("Bad", lambda counter: CODEC.encode(RUDDER_COMMAND, {"mode": 99}))
    assert not sent and r.transmitter.failures["Bad_build"] == 1 and r.build_errors == ["building Bad"]
    assert r.transmitter.record("Bad").counter == -1 and r.transmitter.sent_total == 0


def test_shutdown_sends_mode_safe_then_feather():
    r = Rig()
    r.command(0.1, 1000)
    r.take()
    r.step.shutdown(at(1100))
    frames, _ = r.take()
    assert names(frames) == [RUDDER_COMMAND, WING_COMMAND]
    assert frames[0].signals["mode"] == CommandMode.SAFE and frames[1].signals["mode"] == WingMode.FEATHER
    assert r.transmitter.record(WING_COMMAND).checksum == frames[1].data[3]


def test_the_stamp_policy_reads_the_bus_time_or_the_node_clock():
    bus = StampPolicy(bus_time_stamps=True, use_sim_time=True, own_stamp_offset_ns=5_000_000)
    assert bus.now_s(BridgeTime(7, 2_000_000_000)) == 2.0 and bus.own_stamp_ns(BridgeTime(7, 2_000_000_000)) == 2_005_000_000
    assert bus.now_s(BridgeTime(3_000_000_000, None)) == 3.0 and not bus.started(BridgeTime(3_000_000_000, None))
    wall = StampPolicy(bus_time_stamps=False, use_sim_time=False)
    assert wall.now_s(BridgeTime(4_000_000_000, 1)) == 4.0 and wall.own_stamp_ns(BridgeTime(4, 1)) == 4
    assert wall.started(BridgeTime(0, None))
    sim = StampPolicy(bus_time_stamps=False, use_sim_time=True)
    assert not sim.started(BridgeTime(0, None)) and sim.started(BridgeTime(1, None))
    assert uses_bus_time("auto", use_sim_time=True) and not uses_bus_time("auto", use_sim_time=False)
    assert uses_bus_time("bus_time", use_sim_time=False) and not uses_bus_time("receive_time", use_sim_time=True)
    with pytest.raises(ValueError, match="stamp_source must be one of auto, receive_time, bus_time; found 'gps'"):
        uses_bus_time("gps", use_sim_time=True)
    assert own_stamp_offset_ns(CODEC) == 5_000_000  # half the 10 ms BusTime cycle


def test_stamps_from_frames():
    frame_id, data = CODEC.encode("BusTime", {"time_ms": 1234})
    assert decode_bus_time_ns(CODEC, frame_id, data) == 1_234_000_000
    assert decode_bus_time_ns(CODEC, frame_id, data[:1]) is None
    assert receive_stamp_ns(1.5, 7) == 1_500_000_000 and receive_stamp_ns(0.0, 7) == 7
    with pytest.raises(ValueError, match="must not be negative"):
        receive_stamp_ns(-1.0, 7)


def test_the_centring_law_must_not_overshoot_in_a_command_cycle():
    p = {"centre_time_constant_s": 1.0, "centre_rate_max_rad_s": 0.1745, "centre_deadband_rad": 0.0175,
         "centre_angle_max_age_s": 0.1}
    assert centring_law(p, 0.2) == LAW
    with pytest.raises(ValueError, match="centre_time_constant_s must be at least the command cycle"):
        centring_law({**p, "centre_time_constant_s": 0.1}, 0.2)


def test_no_core_module_imports_rclpy():
    import pkgutil
    import subprocess
    import sys

    import atlantis_can_bridge.core as core

    modules = [m.name for m in pkgutil.iter_modules(core.__path__)]
    assert {"bridge_step", "bridge_clock", "intake", "transmit", "session"} <= set(modules)
    code = "import sys; " + "; ".join(f"import atlantis_can_bridge.core.{m}" for m in modules) + "; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
