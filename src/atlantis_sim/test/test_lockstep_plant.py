"""The lockstep protocol and the simulated modules on the bus, without ROS (atlantis_sim.core.lockstep, .bus_plant).

A fake bus (frames in a list, commands pushed in by the test), a fake wall
clock the test moves, and a recorder of the outputs stand in for python-can,
time.monotonic and the node's publishers. Every frame is the DBC's own.
"""

from __future__ import annotations

import subprocess
import sys
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest

from atlantis_can_bridge.core.command_gate import CommandMode
from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.rudder_frame import RudderCommandReceiver, rudder_command_frame
from atlantis_can_bridge.core.wing_frame import wing_command_frame
from atlantis_gnc.core.navigation import LocalTangentPlane
from atlantis_sim.core.actuator import RudderActuator
from atlantis_sim.core.bus_plant import (
    BusPlant,
    BusPlantSettings,
    CanFrame,
    DiagnosticsReport,
    GivenUp,
    TrueStateRecord,
    start_now,
)
from atlantis_sim.core.errors import SimModuleError
from atlantis_sim.core.faults import FaultSchedule
from atlantis_sim.core.lockstep import AwaitedStep, CommandMatch, Lockstep, WaitAction
from atlantis_sim.core.plant import CatamaranPlant, PlantParameters
from atlantis_sim.core.wing import WingCommandReceiver, WingMode, WingModule

CODEC = CanCodec()
LATENCY_S = 0.02
DEADLINE_S = 0.08


class FakeClock:
    """Wall time the test moves; each reading moves it on by `tick_s` (so a tick's budget runs out)."""

    def __init__(self, tick_s: float = 1e-6) -> None:
        self.now_s = 100.0
        self.tick_s = tick_s

    def __call__(self) -> float:
        self.now_s += self.tick_s
        return self.now_s


@dataclass
class FakeBus:
    """Frames sent (with the sim time they went out at) and frames waiting to be received."""

    sim_time_s: Callable[[], float] = lambda: 0.0
    sent: list[tuple[float, CanFrame]] = field(default_factory=list)
    inbox: deque[CanFrame] = field(default_factory=deque)

    def send(self, frame: CanFrame) -> None:
        self.sent.append((self.sim_time_s(), frame))

    def recv(self, timeout_s: float) -> CanFrame | None:
        return self.inbox.popleft() if self.inbox else None

    def named(self, name: str) -> list[tuple[float, dict[str, float]]]:
        """(sim time, signals) of each data frame `name` sent."""
        fid = CODEC.frame_id(name)
        return [(t, dict(CODEC.decode(f.frame_id, f.data).signals)) for t, f in self.sent
                if f.frame_id == fid and not f.is_error_frame]


@dataclass
class Outputs:
    clocks_ns: list[int] = field(default_factory=list)
    truths: list[TrueStateRecord] = field(default_factory=list)
    reports: list[DiagnosticsReport] = field(default_factory=list)
    given_up: list[GivenUp] = field(default_factory=list)

    def publish_clock(self, time_ns: int) -> None:
        self.clocks_ns.append(time_ns)

    def publish_truth(self, truth: TrueStateRecord) -> None:
        self.truths.append(truth)

    def publish_diagnostics(self, report: DiagnosticsReport) -> None:
        self.reports.append(report)

    def step_given_up(self, given_up: GivenUp) -> None:
        self.given_up.append(given_up)


@dataclass
class Rig:
    sim: BusPlant
    bus: FakeBus
    clock: FakeClock
    outputs: Outputs
    counter: int = 0

    def command(self, stamp_ms: int, rate_rad_s: float = 0.1, mode: CommandMode = CommandMode.CONTROL) -> None:
        """The GNC's RudderCommand answering the fix stamped `stamp_ms`, onto the bus."""
        self.counter += 1
        fid, data = rudder_command_frame(CODEC, rudder_rate_rad_s=rate_rad_s, mode=int(mode), counter=self.counter,
                                         measurement_stamp_ns=stamp_ms * 1_000_000)
        self.bus.inbox.append(CanFrame(fid, data))

    def ticks(self, n: int = 1) -> None:
        for _ in range(n):
            self.sim.tick()

    def run_answering(self, until_s: float, *, rate_rad_s: float = 0.1) -> list[AwaitedStep]:
        """Tick, answering every step that blocks, until sim time `until_s`; the steps answered, in order."""
        answered: list[AwaitedStep] = []
        while self.sim.time_s < until_s:
            self.sim.tick()
            step = self.sim.blocking_step()
            if step is not None and (not answered or answered[-1] != step):
                answered.append(step)
                self.command(step.stamp_ms, rate_rad_s)
        return answered


def make_rig(*, faults: dict[str, object] | None = None, **settings: object) -> Rig:
    values: dict[str, object] = {"command_latency_s": LATENCY_S, "lockstep_wait_s": 0.0, "lockstep_resend_s": 60.0,
                                 "lockstep_timeout_s": 30.0, "start_timeout_s": 30.0, "tick_budget_s": 0.02,
                                 "gps_silent_deadline_s": DEADLINE_S, **settings}
    plant = CatamaranPlant(PlantParameters(seed=7))
    bus = FakeBus()
    bus.sim_time_s = lambda: plant.state.time_s
    clock, outputs = FakeClock(), Outputs()
    sim = BusPlant(settings=BusPlantSettings(**values),  # type: ignore[arg-type]
                   plant=plant, codec=CODEC, faults=FaultSchedule.from_values(faults or {}),
                   plane=LocalTangentPlane(36.8, -121.8), actuator=RudderActuator(LATENCY_S, 0.3),
                   receiver=RudderCommandReceiver(CODEC), wing=WingModule(3.0, 5.0, 1.0),
                   wing_receiver=WingCommandReceiver(CODEC), bus=bus, outputs=outputs, wall_clock_s=clock)
    sim.start()
    return Rig(sim, bus, clock, outputs)


# --- the protocol on its own ------------------------------------------------


def test_a_command_answers_the_awaited_step_with_its_stamp_not_the_oldest():
    lock = Lockstep(command_latency_s=LATENCY_S, resend_s=0.5, timeout_s=10.0, start_timeout_s=20.0)
    first, second = lock.await_step(0.2, 200), lock.await_step(0.4, 400)
    assert lock.blocking_step(0.21) is None and lock.blocking_step(0.22) == first  # answer time + latency
    assert lock.match(400, now_s=1.0) == (CommandMatch.ANSWERS, second)  # late or early, the stamp decides
    assert list(lock.awaiting) == [first] and lock.blocking_step(0.5) == first
    assert lock.match(400, now_s=1.0) == (CommandMatch.REPEAT, None) and lock.stats.repeats == 1
    assert lock.match(600, now_s=1.0) == (CommandMatch.UNMATCHED, None) and lock.stats.unmatched_commands == 1
    assert lock.match(200, now_s=1.0) == (CommandMatch.ANSWERS, first) and not lock.awaiting
    assert lock.stats.gnc_steps == 2


def test_the_wait_resends_every_resend_s_and_gives_up_after_its_bound():
    lock = Lockstep(command_latency_s=LATENCY_S, resend_s=0.5, timeout_s=1.2, start_timeout_s=3.0)
    step = lock.await_step(0.2, 200)
    lock.keep_frames(0.2, ((256, b"\x01" * 8),))
    assert lock.begin_wait(10.0) and not lock.begin_wait(10.1)  # one wait, begun once
    assert lock.poll(step, 10.49) == (WaitAction.WAIT,)
    assert lock.poll(step, 10.5) == (WaitAction.RESEND,) and lock.frames_of(step) == ((256, b"\x01" * 8),)
    assert lock.poll(step, 10.9) == (WaitAction.WAIT,)  # counted from the last resend
    assert lock.poll(step, 11.0) == (WaitAction.RESEND,) and lock.stats.resends == 2
    assert lock.poll(step, 11.2) == (WaitAction.WAIT,)  # not past the bound yet (1.2 s after 10.0)
    assert lock.poll(step, 11.5) == (WaitAction.RESEND, WaitAction.GIVE_UP)
    lock.give_up(step, 11.5)
    assert not lock.awaiting and lock.frames_of(step) == () and lock.stats.timeouts == 1
    assert lock.stats.wait_total_s == pytest.approx(1.5) and lock.blocked_since_s is None
    assert lock.limit_s(AwaitedStep(0.0, 0)) == 3.0 and lock.limit_s(step) == 1.2  # the first fix may wait longer


def test_poll_needs_a_wait_begun():
    lock = Lockstep(command_latency_s=LATENCY_S, resend_s=0.5, timeout_s=1.0, start_timeout_s=1.0)
    with pytest.raises(RuntimeError, match="needs a wait begun"):
        lock.poll(lock.await_step(0.0, 0), 1.0)


# --- the plant on the bus -----------------------------------------------------


def test_a_step_waits_for_its_command_and_the_command_acts_at_fix_plus_latency():
    rig = make_rig()
    rig.ticks()
    assert rig.sim.blocking_step() == AwaitedStep(0.0, 0) and rig.sim.time_s == pytest.approx(LATENCY_S)
    rig.clock.now_s += 20.0  # however long it waits (below its bound, 30 s), sim time does not move on
    rig.ticks(20)
    assert rig.sim.time_s == pytest.approx(LATENCY_S) and rig.sim.stats.timeouts == 0
    rig.command(0, rate_rad_s=0.2)
    rig.ticks()
    step = rig.sim.blocking_step()
    assert step is not None and (step.answer_s, step.stamp_ms) == (pytest.approx(0.2), 200)  # every other fix paces
    assert rig.sim.time_s == pytest.approx(0.22)
    assert rig.sim.plant.state.rudder_rate_rad_s == pytest.approx(0.2)
    assert rig.sim.plant.state.rudder_angle_rad == pytest.approx(0.2 * 0.2, abs=2e-3)  # slewing since 0.02 s
    assert rig.sim.stats.gnc_steps == 2 and rig.sim.receiver.accepted == 1


def test_an_unmatched_command_is_counted_and_does_not_end_the_wait():
    rig = make_rig()
    rig.ticks()
    rig.command(600, rate_rad_s=0.3)  # for another fix: not the one awaited
    rig.ticks(3)
    assert rig.sim.stats.unmatched_commands == 1 and rig.sim.time_s == pytest.approx(LATENCY_S)
    assert rig.sim.actuator.rate_rad_s == 0.0 and not rig.sim.actuator.pending
    rig.command(0)
    rig.ticks()
    assert rig.sim.time_s == pytest.approx(0.22)
    rig.command(0)  # the answer again (a resend crossed it): a repeat, ignored
    rig.ticks()
    assert rig.sim.stats.repeats == 1 and rig.sim.time_s == pytest.approx(0.22)


def test_a_blocked_step_resends_its_fix_frames_after_resend_s():
    rig = make_rig(lockstep_resend_s=0.5)
    rig.ticks()
    at_fix = [f for t, f in rig.bus.sent if t == 0.0 and not CODEC.decode(f.frame_id, f.data).name.startswith("Heartbeat")]
    assert {CODEC.decode(f.frame_id, f.data).name for f in at_fix} >= {"BusTime", "GPS_Position", "GPS_Velocity"}
    sent_before, clocks_before = len(rig.bus.sent), len(rig.outputs.clocks_ns)
    rig.clock.now_s += 0.4
    rig.ticks()
    assert len(rig.bus.sent) == sent_before and rig.sim.stats.resends == 0
    rig.clock.now_s += 0.2
    rig.ticks()
    assert [f for _, f in rig.bus.sent[sent_before:]] == at_fix  # the same bytes, in the same order
    assert rig.sim.stats.resends == 1 and rig.outputs.clocks_ns[clocks_before:] == [round(LATENCY_S * 1e9)]


def test_a_step_is_given_up_after_its_bound_and_a_late_command_then_does_not_act():
    rig = make_rig(lockstep_timeout_s=1.0, start_timeout_s=5.0)
    rig.ticks()
    rig.clock.now_s += 4.9
    rig.ticks()
    assert rig.sim.stats.timeouts == 0  # the fix at 0 s has start_timeout_s
    rig.clock.now_s += 0.2
    rig.ticks()
    assert rig.outputs.given_up == [GivenUp(0.0, 5.0, 1)] and rig.sim.time_s == pytest.approx(0.22)
    rig.clock.now_s += 1.1
    rig.ticks()
    (late,) = rig.outputs.given_up[1:]
    assert (late.answer_s, late.limit_s, late.timeouts) == (pytest.approx(0.2), 1.0, 2)
    assert rig.sim.time_s == pytest.approx(0.42)
    rig.command(200, rate_rad_s=0.3)  # late for a step given up: unmatched, and a control command does not act
    rig.ticks()
    assert rig.sim.stats.unmatched_commands == 1 and not rig.sim.actuator.pending
    rig.command(200, rate_rad_s=-0.1, mode=CommandMode.SAFE)  # the bridge's safe command acts out of step, at once
    rig.ticks()
    assert rig.sim.stats.unmatched_commands == 2 and rig.sim.actuator.pending[0][2] == -0.1
    report = rig.sim.diagnostics()
    assert report.level == 1 and report.message == "commands missed or refused" and ("timeouts", "2") in report.values


def test_the_plant_answered_each_step_runs_on_at_the_gnc_period():
    rig = make_rig()
    steps = rig.run_answering(2.0)
    assert [s.stamp_ms for s in steps] == list(range(0, 2001, 200))
    assert all(s.answer_s == pytest.approx(s.stamp_ms / 1e3) for s in steps)
    assert rig.sim.stats.timeouts == 0 and rig.sim.stats.unmatched_commands == 0
    assert [t for t, _ in rig.bus.named("GPS_Position")] == pytest.approx([0.1 * k for k in range(21)])
    assert len(rig.outputs.truths) >= 20 and rig.outputs.reports  # true state at 10 Hz, diagnostics at 1 Hz


# --- fault windows --------------------------------------------------------------


def test_gps_silent_in_lockstep_awaits_the_deadline_step_stamped_with_the_missed_epoch():
    rig = make_rig(faults={"gps_silent_windows_s": [1.0, 0.5]})
    steps = rig.run_answering(2.5)
    fixes = [round(t * 1e3) for t, _ in rig.bus.named("GPS_Position")]
    assert fixes == [k for k in range(0, 2601, 100) if not 1000 <= k < 1500]  # silent from 1.0 s, back at 1.5 s
    assert not [t for t, _ in rig.bus.named("Heartbeat_GPS") if 1.0 <= t < 1.5]
    assert [s.stamp_ms for s in steps] == list(range(0, 2601, 200))  # the pacing goes on through the window
    deadline_steps = [s for s in steps if 1000 <= s.stamp_ms < 1500]
    assert [s.answer_s for s in deadline_steps] == pytest.approx([1.0 + DEADLINE_S, 1.2 + DEADLINE_S, 1.4 + DEADLINE_S])
    assert rig.sim.fault_counts["gps_silent_epochs"] == 5 and rig.sim.stats.timeouts == 0


def test_gps_silent_without_deadline_steps_awaits_nothing_in_the_window():
    rig = make_rig(faults={"gps_silent_windows_s": [1.0, 0.5]}, gps_silent_lockstep=False)
    steps = rig.run_answering(2.5)
    assert not [s for s in steps if 1000 <= s.stamp_ms < 1500]
    assert [s.stamp_ms for s in steps if s.stamp_ms >= 1500][0] == 1500  # the first fix after the window paces


def test_no_fix_heading_silence_jump_and_error_frames_at_their_times():
    rig = make_rig(faults={"gps_no_fix_windows_s": [0.5, 0.5], "heading_silent_windows_s": [1.2, 0.3],
                           "gps_jump_at_s": 1.6, "gps_jump_m": 50.0, "error_frames_at_s": [1.75]})
    rig.run_answering(2.0)
    velocity = rig.bus.named("GPS_Velocity")
    inside = [s for t, s in velocity if 0.5 - 1e-9 <= t < 1.0 - 1e-9]
    assert len(inside) == 5 and all(s["fix_status"] == 0 and s["satellites"] == 3 for s in inside)
    assert all(s["fix_status"] == 2 for t, s in velocity if not 0.5 - 1e-9 <= t < 1.0 - 1e-9)
    frozen = next(s for t, s in rig.bus.named("GPS_Position") if abs(t - 0.4) < 1e-6)  # the last fix's
    assert all(s == frozen for t, s in rig.bus.named("GPS_Position") if 0.5 - 1e-9 <= t < 1.0 - 1e-9)
    heading = [t for t, _ in rig.bus.named("Heading")]
    assert not [t for t in heading if 1.2 - 1e-9 <= t < 1.5 - 1e-9] and [t for t in heading if 1.1 < t < 1.6]
    assert rig.sim.fault_counts["heading_silent_frames"] == 30 and rig.sim.fault_counts["gps_jumps"] == 1
    plane = LocalTangentPlane(36.8, -121.8)
    north = {round(t * 10): plane.to_enu(s["latitude_deg"], s["longitude_deg"])[1] for t, s in rig.bus.named("GPS_Position")}
    assert north[16] - (north[15] + north[17]) / 2 == pytest.approx(50.0, abs=1.0)  # one epoch 50 m north
    errors = [(t, f) for t, f in rig.bus.sent if f.is_error_frame]
    assert len(errors) == 2 and all(t == pytest.approx(1.75) for t, _ in errors)
    assert rig.sim.fault_counts["error_frames"] == 2


def test_an_unplugged_actuator_applies_nothing_sends_no_heartbeat_and_its_commands_still_end_the_wait():
    rig = make_rig(faults={"actuator_unplugged_windows_s": [0.9, 1.2]})
    steps = rig.run_answering(2.5, rate_rad_s=0.2)
    assert [s.stamp_ms for s in steps] == list(range(0, 2601, 200)) and rig.sim.stats.timeouts == 0
    assert [t for t, _ in rig.bus.named("Heartbeat_RUDDER_ACTUATOR")] == [0.0]  # those of 1 s and 2 s not sent
    # the answers to the steps of 1.0 ... 2.0 s came in [0.9, 2.1): they ended the wait, counted, not applied
    assert rig.sim.fault_counts["actuator_unplugged_frames"] == 6
    assert len(rig.bus.inbox) == 1  # the answer to the last step (2.6 s) not yet taken
    assert rig.sim.receiver.accepted == len(steps) - 1 - 6


def test_a_wing_frame_acts_at_the_boundary_of_the_next_step_in_lockstep():
    rig = make_rig()
    steps = rig.run_answering(0.3)  # blocked at 0.42 s on the step of 0.4 s, its answer on the bus
    assert steps[-1].stamp_ms == 400 and rig.sim.time_s == pytest.approx(0.42)
    fid, data = wing_command_frame(CODEC, mode=int(WingMode.FEATHER), counter=1)
    rig.bus.inbox.append(CanFrame(fid, data))  # at 0.42 s, after the step of 0.4 s began
    rig.ticks()
    assert rig.sim.time_s == pytest.approx(0.62) and rig.sim.wing.commanded is WingMode.TRIM  # not at its arrival
    rig.command(600)
    rig.ticks()  # the frame came before the fix of 0.6 s: it acts at that step's boundary, 0.62 s
    assert rig.sim.wing.commanded is WingMode.FEATHER and rig.sim.wing.last_valid_s == pytest.approx(0.62)


# --- free-running, start, settings ---------------------------------------------------


def test_free_running_keeps_sim_time_at_speed_factor_times_the_wall_clock():
    rig = make_rig(lockstep=False, speed_factor=2.0, wall_tick_s=0.01)
    rig.clock.tick_s = 0.0
    rig.ticks()  # the first tick sets the wall origin
    start_s = rig.sim.time_s
    assert rig.sim.time_s == start_s
    rig.clock.now_s += 0.02
    rig.ticks()
    assert rig.sim.time_s - start_s == pytest.approx(0.04)  # 2 x 0.02 s
    rig.clock.now_s += 10.0  # a stall: it catches up at most 4 ticks' worth (4 x 2 steps) per tick
    rig.ticks()
    assert rig.sim.time_s - start_s == pytest.approx(0.04 + 0.08)
    assert not rig.sim.protocol.awaiting  # nothing awaited when free-running


def test_the_start_waits_for_its_listeners_or_its_timeout():
    assert start_now([], waited_s=0.0, start_timeout_s=20.0)
    assert not start_now(["/clock subscribers 0/1"], waited_s=19.9, start_timeout_s=20.0)
    assert start_now(["/clock subscribers 0/1"], waited_s=20.1, start_timeout_s=20.0)


def test_the_deadline_step_and_its_latency_must_fit_in_a_gnc_period():
    with pytest.raises(SimModuleError, match=r"gps_silent_deadline_s \+ command_latency_s must be less than "
                                             r"gnc_period_s \(0.2 s\); found 0.15 \+ 0.05 s"):
        BusPlantSettings(gps_silent_deadline_s=0.15, command_latency_s=0.05)


def test_the_lockstep_cores_do_not_import_rclpy():
    code = "import sys, atlantis_sim.core.lockstep, atlantis_sim.core.bus_plant; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
