"""The simulated boat's CAN modules on the bus, stepped by sim time and paced by the lockstep (no ROS).

:class:`BusPlant` is everything plant_sim decides: which frames are due at each
10 ms integration step (BusTime first, then GPS, heading, rudder angle sensor,
hull speed, anemometer, wing tail, each module's 1 Hz heartbeat with its
rolling counter and status), what they carry, which ones a fault window
silences or changes, what a RudderCommand or WingCommand frame does, and the
tick state machine (:meth:`BusPlant.tick`) that integrates until blocked on a
GNC step's command (:mod:`atlantis_sim.core.lockstep` states that contract) or
out of the tick's wall budget, or free-runs at `speed_factor` x the wall clock.

Everything from outside is injected: the wall clock (a callable returning
monotonic seconds), the bus (:class:`FrameBus`: frames in and out) and the
outputs (:class:`PlantOutputs`: /clock, the true state, diagnostics, a step
given up). The node converts these to and from ROS messages.

Wing frames in lockstep: a WingCommand frame carries no stamp, so its arrival
in sim time would depend on the machine's load. A valid frame acts only at a
GNC step boundary (fix time + command_latency_s, where the plant waits for the
step's command): at the boundary of the first step whose fix the plant sends
after the frame came. The bridge sends the 1 s cycle frame just before a step
k's rudder command (atlantis_can_bridge.core.wing_cycle): it acts at step k+1's
boundary, the same on an idle and a busy machine. A change of mode the GNC
commands at step k goes just before step k+1's command, so it acts at k+2's
boundary. Only the bridge's own changes (command loss, shutdown) go at once,
when no command paces them. The 3 s contract counts from those boundaries.
Free-running: at its arrival.

Faults (atlantis_sim.core.faults, parameters `faults.*`): GPS without fix
(frames go on, fix_status 0 and satellites 3, position and velocity frozen at
the last fix's; lockstep as usual: those fixes pace), GPS silent and heading
silent (the module sends no frame, heartbeat included), actuator unplugged (it
applies no frame and sends no heartbeat; in lockstep its step's command still
ends the wait), a GPS jump (one epoch moved north), error frames (an
error-passive controller error and a bus-off, SocketCAN's layout).

GPS silent in lockstep, with `faults.gps_silent_lockstep` (the default; `gps_silent_lockstep` here): the
plant does what line_guidance does. A silent epoch that would have paced a
step is the expected fix; if no fix comes by ``epoch +
faults.gps_silent_deadline_s`` (line_guidance's fix_timeout_s, 0.08 s), the GNC
steps without it (dead reckoning), stamped with the epoch, and the pacing goes
on from there; so the plant integrates to ``epoch + deadline +
command_latency_s``, publishes /clock there (the GNC's deadline timer fires on
it) and waits for the command stamped with the epoch, which acts at that time,
exactly as for a fix. A fix that comes within the deadline (the window ended)
paces in its place, for both. So the loop goes on, deterministic, through any
silence, and resumes on the fixes without a special case. With
`faults.gps_silent_lockstep` false (a GNC without deadline steps), the plant
waits for nothing during the window: sim time runs ahead of the GNC as fast as
the plant integrates and the commands act when they come (not deterministic);
lockstep resumes with the first fix after the window, which paces.
"""

from __future__ import annotations

import copy
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from atlantis_can_bridge.core.bus import CAN_ERR_BUSOFF
from atlantis_can_bridge.core.command_gate import CommandMode
from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.errors import CanBridgeError
from atlantis_can_bridge.core.rudder_frame import RUDDER_COMMAND, CommandCheck, RudderCommandReceiver, stamp_ms
from atlantis_gnc.core.navigation import FixPacer, LocalTangentPlane

from .actuator import RudderActuator
from .errors import SimModuleError
from .faults import FaultSchedule
from .lockstep import AwaitedStep, CommandMatch, Lockstep, LockstepStats, WaitAction
from .plant import CatamaranPlant, PlantState, SensorReadings
from .wing import WING_COMMAND, WingCommandReceiver, WingMode, WingModule

__all__ = ["BUS_TIME", "GPS_FIX", "GPS_VELOCITY", "SIM_MODULES", "SILENT_MODULES", "BusPlant", "BusPlantSettings",
           "CanFrame", "DiagnosticsReport", "FrameBus", "GivenUp", "PlantOutputs", "TrueStateRecord", "start_now"]

SIM_MODULES = ("CLOCK", "GPS", "HEADING", "RUDDER_SENSOR", "RUDDER_ACTUATOR", "HULL_SPEED", "ANEMOMETER", "WING")
"""The boat's modules the simulator plays (every one but the GNC computer), and the bus time master."""
BUS_TIME = "BusTime"
GPS_FIX = "GPS_Position"
GPS_VELOCITY = "GPS_Velocity"
SILENT_MODULES = {"GPS": "gps_silent", "HEADING": "heading_silent", "RUDDER_ACTUATOR": "actuator_unplugged"}
"""Modules a fault window silences (every frame they send), and the schedule's question for it."""
_OUT_OF_STEP_MODES = frozenset({CommandMode.HOLD, CommandMode.SAFE})
"""Modes that act even when they answer no awaited step: the bridge's own safe commands (HOLD, SAFE)."""
CAN_ERR_CRTL = 0x04
"""SocketCAN error class (linux/can/error.h): controller problem, details in data[1]."""
CAN_ERR_CNT = 0x200
"""SocketCAN error class: TX/RX error counters in data[6] and data[7]."""
CAN_ERR_CRTL_TX_PASSIVE = 0x20
_ERROR_PASSIVE_COUNT = 128
_NO_FIX_SATELLITES = 3
_FIX_SATELLITES = 9
_FIX_STATUS_FIX = 2
_FREE_RUN_TICKS_MAX = 4
"""Free-running: at most this many ticks' worth of steps in one tick (catching up after a stall)."""
_EPS_S = 1e-9


@dataclass(frozen=True)
class CanFrame:
    """One CAN frame as the core sees it: 11-bit id, data bytes, and the two kinds that are not data."""

    frame_id: int
    data: bytes
    is_error_frame: bool = False
    is_remote_frame: bool = False


class FrameBus(Protocol):
    """The simulated bus: frames out, frames in (None when none came within `timeout_s` of wall time)."""

    def send(self, frame: CanFrame) -> None: ...

    def recv(self, timeout_s: float) -> CanFrame | None: ...


@dataclass(frozen=True)
class TrueStateRecord:
    """The plant's true state at `stamp_ns` (scoring only), SI units, ENU."""

    stamp_ns: int
    east_m: float
    north_m: float
    latitude_deg: float
    longitude_deg: float
    yaw_rad: float
    yaw_rate_rad_s: float
    course_rad: float
    speed_over_ground_mps: float
    water_speed_mps: float
    sway_mps: float
    rudder_angle_rad: float
    rudder_rate_rad_s: float
    wind_speed_mps: float


@dataclass(frozen=True)
class DiagnosticsReport:
    """The simulator's counts at `stamp_ns`: level 0 ok, 1 when commands were missed or refused."""

    stamp_ns: int
    level: int
    message: str
    values: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class GivenUp:
    """A step given up: no command for the fix at `answer_s` (sim) after `limit_s` of wall time."""

    answer_s: float
    limit_s: float
    timeouts: int


class PlantOutputs(Protocol):
    """Where the core's outputs go (the node: messages on topics, and a log line for a step given up)."""

    def publish_clock(self, time_ns: int) -> None: ...

    def publish_truth(self, truth: TrueStateRecord) -> None: ...

    def publish_diagnostics(self, report: DiagnosticsReport) -> None: ...

    def step_given_up(self, given_up: GivenUp) -> None: ...


@dataclass(frozen=True)
class BusPlantSettings:
    """The pace of the simulation, s; each one is the plant_sim parameter of the same name."""

    lockstep: bool = True
    speed_factor: float = 1.0
    wall_tick_s: float = 0.001
    gnc_period_s: float = 0.2
    pace_tolerance_s: float = 0.05
    command_latency_s: float = 0.02
    lockstep_timeout_s: float = 10.0
    lockstep_resend_s: float = 0.5
    lockstep_wait_s: float = 0.002
    tick_budget_s: float = 0.02
    clock_period_s: float = 0.1
    diagnostics_period_s: float = 1.0
    true_state_period_s: float = 0.1
    start_timeout_s: float = 20.0
    gps_silent_lockstep: bool = True
    gps_silent_deadline_s: float = 0.08

    def __post_init__(self) -> None:
        if self.gps_silent_deadline_s + self.command_latency_s >= self.gnc_period_s:
            raise SimModuleError(f"parameters faults.gps_silent_deadline_s + command_latency_s must be less than "
                                 f"gnc_period_s ({self.gnc_period_s} s); found {self.gps_silent_deadline_s} + "
                                 f"{self.command_latency_s} s")


def start_now(missing: Sequence[str], *, waited_s: float, start_timeout_s: float) -> bool:
    """True when the run starts: nothing it waits for is missing, or it waited longer than `start_timeout_s`."""
    return not missing or waited_s > start_timeout_s


def _ns(time_s: float) -> int:
    return round(time_s * 1e9)


class BusPlant:
    """The plant, its CAN modules and the lockstep, driven by :meth:`tick` (see the module docstring)."""

    def __init__(self, *, settings: BusPlantSettings, plant: CatamaranPlant, codec: CanCodec, faults: FaultSchedule,
                 plane: LocalTangentPlane, actuator: RudderActuator, receiver: RudderCommandReceiver,
                 wing: WingModule, wing_receiver: WingCommandReceiver, bus: FrameBus, outputs: PlantOutputs,
                 wall_clock_s: Callable[[], float]) -> None:
        self.settings = s = settings
        self.plant, self.codec, self.faults, self.plane = plant, codec, faults, plane
        self.actuator, self.receiver, self.wing, self.wing_receiver = actuator, receiver, wing, wing_receiver
        self.bus, self.outputs, self.wall_clock_s = bus, outputs, wall_clock_s
        self.protocol = Lockstep(command_latency_s=s.command_latency_s, resend_s=s.lockstep_resend_s,
                                 timeout_s=s.lockstep_timeout_s, start_timeout_s=s.start_timeout_s)
        self.command_id = codec.frame_id(RUDDER_COMMAND)
        self.wing_id = codec.frame_id(WING_COMMAND)
        self.wing_inbox: list[WingMode] = []  # lockstep: valid frames waiting for the next GNC step boundary
        self.boundaries: deque[tuple[float, list[WingMode]]] = deque()  # lockstep: step boundaries ahead, their frames
        self.gps_period_s = codec.cycle_time_s(GPS_FIX)
        self.last_gps: dict[str, dict[str, float]] = {}  # the last values each GPS frame carried (frozen without a fix)
        self.fault_counts = {"gps_no_fix_frames": 0, "gps_silent_epochs": 0, "heading_silent_frames": 0,
                             "actuator_unplugged_frames": 0, "gps_jumps": 0, "error_frames": 0}
        self.last_error_check_s = -1.0
        self.missed_epoch_s: float | None = None  # lockstep, GPS silent: an epoch that would have paced, deadline ahead
        self.pacer = FixPacer(s.gnc_period_s, s.pace_tolerance_s)
        names = [n for n in codec.message_names if codec.sender(n) in SIM_MODULES]
        names.sort(key=lambda n: n != BUS_TIME)  # the time of a step goes first, then its frames
        self.schedule = {name: [0.0, codec.cycle_time_s(name)] for name in names}  # name -> [next_s, cycle_s]
        self.heartbeat_ids = {codec.frame_id(n) for n in self.schedule if n.startswith("Heartbeat_")}
        self.heartbeat_counters = dict.fromkeys(SIM_MODULES, 0)
        self.gps_counter = 0
        self.steps_per_tick: int = max(1, round(s.speed_factor * s.wall_tick_s / plant.params.step_s))
        self.wall_start: tuple[float, float] | None = None
        self.next_truth_s = 0.0
        self.next_clock_s = 0.0
        self.next_diagnostics_s = 0.0

    @property
    def time_s(self) -> float:
        return self.plant.state.time_s

    @property
    def stats(self) -> LockstepStats:
        return self.protocol.stats

    def start(self) -> None:
        """The run starts: the frames due at time 0 and the first /clock go out."""
        self.send_due(self.time_s)
        self.publish_clock()

    def tick(self) -> None:
        """One tick of the wall timer: lockstep or free-running."""
        if self.settings.lockstep:
            self.run_lockstep()
        else:
            self.drain()
            for _ in range(self.steps_due()):
                self.advance()

    # --- frames in --------------------------------------------------------

    def drain(self, timeout_s: float = 0.0) -> None:
        """Handle every frame on the bus, waiting up to `timeout_s` (wall) for the first."""
        frame = self.bus.recv(timeout_s)
        while frame is not None:
            self.handle_frame(frame)
            frame = self.bus.recv(0.0)

    def handle_frame(self, frame: CanFrame) -> None:
        """One frame from the bus: RudderCommand to the actuator, WingCommand to the wing; the rest is not ours."""
        if frame.is_error_frame or frame.is_remote_frame:
            return
        if frame.frame_id == self.wing_id:
            self.handle_wing_frame(frame.data)
            return
        if frame.frame_id != self.command_id:
            return
        unplugged = self.faults.actuator_unplugged(self.time_s)
        if unplugged:
            # the actuator sees nothing; the frame still answers its lockstep step (the wait is the simulator's)
            self.fault_counts["actuator_unplugged_frames"] += 1
            try:
                signals = self.codec.decode(frame.frame_id, frame.data).signals
            except CanBridgeError:
                return
        else:
            verdict, signals = self.receiver.check(frame.frame_id, frame.data)
            if verdict is not CommandCheck.VALID:
                self.actuator.refuse(received_s=self.time_s)
                return
        received_s, in_step = self.time_s, True
        if self.settings.lockstep:
            match, step = self.protocol.match(int(signals["stamp_ms"]), self.wall_clock_s())
            if step is not None:
                received_s = step.answer_s
            elif match is CommandMatch.REPEAT:
                return  # the answer to a step already taken, again (a resend crossed it)
            else:
                if int(signals["mode"]) not in _OUT_OF_STEP_MODES:
                    return  # late for a step given up on; only a safe command (the bridge's) acts out of step
                in_step = False
        if not unplugged:
            self.actuator.command(signals["rudder_rate_rad_s"], int(signals["mode"]), received_s=received_s,
                                  in_step=in_step)

    def handle_wing_frame(self, data: bytes) -> None:
        """A WingCommand frame: checked; valid ones act at once (free-running) or at the next step boundary (lockstep)."""
        verdict, mode = self.wing_receiver.check(self.wing_id, data)
        if verdict is not CommandCheck.VALID or mode is None:
            self.wing.refuse(at_s=self.time_s)
            return
        if self.settings.lockstep:
            self.wing_inbox.append(mode)
        else:
            self.wing.command(mode, at_s=self.time_s)

    def reach_boundaries(self) -> None:
        """Lockstep: at each GNC step boundary reached, the wing takes the frames that came before its step began."""
        while self.boundaries and self.boundaries[0][0] <= self.time_s + _EPS_S:
            _, modes = self.boundaries.popleft()
            for mode in modes:
                self.wing.command(mode, at_s=self.time_s)

    # --- stepping ---------------------------------------------------------

    def blocking_step(self) -> AwaitedStep | None:
        """The oldest awaited GNC step whose command must act before the next integration step."""
        return self.protocol.blocking_step(self.time_s)

    def run_lockstep(self) -> None:
        """Integrate until blocked on a GNC step's command or out of this tick's wall budget.

        While blocked, the step's frames (those sent at the fix's time, the same bytes) go out again every
        `lockstep_resend_s` of wall time: a message lost anywhere on the way (DDS still matching at start-up,
        a full buffer on a busy machine) is then made good in well under the timeout. The nodes treat a
        repeat as a repeat: line_guidance and lqg_controller answer a stamp they have answered with the
        same message, the estimator does not step again, and the plant takes only the command it waits for.
        """
        s = self.settings
        budget_end = self.wall_clock_s() + s.tick_budget_s
        self.drain()
        while self.wall_clock_s() < budget_end:
            step = self.blocking_step()
            if step is None:
                self.advance()
                continue
            if self.protocol.begin_wait(self.wall_clock_s()):
                self.publish_clock()
            self.drain(s.lockstep_wait_s)
            if self.blocking_step() is not step:
                continue
            actions = self.protocol.poll(step, self.wall_clock_s())
            if WaitAction.RESEND in actions:
                self.publish_clock()
                for frame_id, data in self.protocol.frames_of(step):
                    self.bus.send(CanFrame(frame_id, data))
            if WaitAction.GIVE_UP in actions:
                self.protocol.give_up(step, self.wall_clock_s())
                self.outputs.step_given_up(GivenUp(step.answer_s, self.protocol.limit_s(step), self.stats.timeouts))
                continue
            if s.lockstep_wait_s == 0.0:
                return  # let the nodes sharing this executor (sim_with_bridge) run

    def steps_due(self) -> int:
        """Free-running: steps that keep sim time at `speed_factor` x the wall time since the first tick (at most 4
        ticks' worth)."""
        now = self.wall_clock_s()
        if self.wall_start is None:
            self.wall_start = (now, self.time_s)
        wall0, sim0 = self.wall_start
        behind_s: float = sim0 + self.settings.speed_factor * (now - wall0) - self.time_s
        return max(0, min(_FREE_RUN_TICKS_MAX * self.steps_per_tick, math.floor(behind_s / self.plant.params.step_s + _EPS_S)))

    def advance(self) -> None:
        """One integration step, then the frames, true state, /clock and diagnostics due at its end."""
        s = self.settings
        self.reach_boundaries()
        self.plant.wing_feathered = self.wing.mode_at(self.time_s) is WingMode.FEATHER
        state = self.plant.step(self.actuator.rate_at(self.time_s, self.plant.state.rudder_angle_rad))
        t = state.time_s
        self.send_due(t)
        if self.missed_epoch_s is not None and t + _EPS_S >= self.missed_epoch_s + s.gps_silent_deadline_s:
            self.step_without_fix(self.missed_epoch_s)
        for _ in range(self.faults.error_frames_between(self.last_error_check_s, t)):
            self.send_error_frames()
        self.last_error_check_s = t
        if t + _EPS_S >= self.next_truth_s:
            self.next_truth_s += s.true_state_period_s
            self.outputs.publish_truth(self.true_state(state, _ns(t)))
        if t + _EPS_S >= self.next_clock_s:
            self.publish_clock()
        if t + _EPS_S >= self.next_diagnostics_s:
            self.next_diagnostics_s += s.diagnostics_period_s
            self.publish_diagnostics()

    def publish_clock(self) -> None:
        self.outputs.publish_clock(_ns(self.time_s))
        while self.next_clock_s <= self.time_s + _EPS_S:
            self.next_clock_s += self.settings.clock_period_s

    def publish_diagnostics(self) -> None:
        self.outputs.publish_diagnostics(self.diagnostics())

    # --- frames out -------------------------------------------------------

    def send_due(self, t: float) -> list[tuple[int, bytes]]:
        """Send the frames due at `t` (BusTime first) but those of a module a fault silences; returns them."""
        due = [name for name, (next_s, _) in self.schedule.items() if t + _EPS_S >= next_s]
        sent: list[tuple[int, bytes]] = []
        if not due:
            return sent
        s = self.plant.sensors()
        t_ns = _ns(t)
        for name in due:
            entry = self.schedule[name]
            entry[0] += entry[1]
            if self.silenced(name, t):
                if name == GPS_FIX:
                    self.fault_counts["gps_silent_epochs"] += 1
                    if (self.settings.lockstep and self.settings.gps_silent_lockstep and self.missed_epoch_s is None
                            and copy.copy(self.pacer).paces(t_ns)):
                        self.missed_epoch_s = t
                elif name.startswith("Heading"):
                    self.fault_counts["heading_silent_frames"] += 1
                continue
            frame_id, data = self.codec.encode(name, self.codec.saturate(name, self.frame_values(name, s, t_ns)))
            self.bus.send(CanFrame(frame_id, data))
            sent.append((frame_id, data))
            if name == GPS_FIX and self.settings.lockstep:
                self.missed_epoch_s = None  # a fix within the deadline of a missed one paces in its place
                if self.pacer.paces(t_ns):
                    self.await_step(t, stamp_ms(t_ns))
        # a pacing step: keep its frames for a resend
        self.protocol.keep_frames(t, tuple(f for f in sent if f[0] not in self.heartbeat_ids))
        return sent

    def step_without_fix(self, epoch_s: float) -> None:
        """GPS silent: no fix came by the deadline of the epoch that would have paced; the GNC steps without one,
        stamped with that epoch (line_guidance's deadline step), and the plant waits for its command as for a fix."""
        epoch_ns = _ns(epoch_s)
        self.pacer.paces(epoch_ns)  # the phase goes on from the missed epoch, as in line_guidance's pacer
        self.missed_epoch_s = None
        self.await_step(epoch_s + self.settings.gps_silent_deadline_s, stamp_ms(epoch_ns))

    def await_step(self, answer_s: float, stamp: int) -> None:
        """Lockstep: a GNC step whose command (stamped `stamp` ms) acts at `answer_s` + command_latency_s."""
        self.protocol.await_step(answer_s, stamp)
        # the wing frames that came before this step began act at its boundary: the GNC sent them in answer to an
        # earlier step (this step's fix is on the bus only now), whatever the order they and its commands came in
        self.boundaries.append((answer_s + self.settings.command_latency_s, self.wing_inbox))
        self.wing_inbox = []

    def silenced(self, name: str, t: float) -> bool:
        """True when a fault keeps message `name`'s module quiet at `t`."""
        question = SILENT_MODULES.get(self.codec.sender(name))
        return question is not None and bool(getattr(self.faults, question)(t))

    def send_error_frames(self) -> None:
        """An error frame (controller error-passive, with its counters) and a bus-off error frame, SocketCAN's layout:
        the error class in the id, details in the data (linux/can/error.h)."""
        passive = bytearray(8)
        passive[1], passive[6] = CAN_ERR_CRTL_TX_PASSIVE, _ERROR_PASSIVE_COUNT
        for class_bits, data in ((CAN_ERR_CRTL | CAN_ERR_CNT, bytes(passive)), (CAN_ERR_BUSOFF, bytes(8))):
            self.bus.send(CanFrame(class_bits, data, is_error_frame=True))
            self.fault_counts["error_frames"] += 1

    def frame_values(self, name: str, s: SensorReadings, t_ns: int) -> dict[str, float]:
        """The signal values of message `name` at `t_ns` (heartbeat and GPS counters advance)."""
        if name == BUS_TIME:
            return {"time_ms": t_ns // 1_000_000}
        if name.startswith("Heartbeat_"):
            module = name.removeprefix("Heartbeat_")
            self.heartbeat_counters[module] = (self.heartbeat_counters[module] + 1) % 256
            return {"counter": self.heartbeat_counters[module], "status": int(self.module_status(module, t_ns / 1e9))}
        if name in (GPS_FIX, GPS_VELOCITY):
            return self.gps_values(name, s, t_ns / 1e9)
        if name == "Heading":
            return {"yaw_rad": s.heading_rad, "yaw_rate_rad_s": s.yaw_rate_rad_s}
        if name == "RudderAngle":
            return {"angle_rad": s.rudder_angle_rad}
        if name == "HullSpeed":
            return {"speed_mps": s.water_speed_mps}
        if name == "ApparentWind":
            return {"speed_mps": s.apparent_wind_speed_mps, "angle_rad": s.apparent_wind_angle_rad}
        if name == "WingTail":
            return {"tail_angle_rad": s.wing_tail_angle_rad}
        raise KeyError(f"plant_sim does not know how to fill {name}")

    def module_status(self, module: str, t: float) -> int:
        if module == "RUDDER_ACTUATOR":
            return int(self.actuator.status_at(t))
        if module == "WING":
            return int(self.wing.status_at(t))
        return 0

    def gps_values(self, name: str, s: SensorReadings, t: float) -> dict[str, float]:
        """A GPS frame's values: the receiver's fix, frozen with fix_status 0 in a no-fix window, jumped once."""
        if name == GPS_VELOCITY:
            self.gps_counter = (self.gps_counter + 1) % 256
        if self.faults.gps_no_fix(t):
            self.fault_counts["gps_no_fix_frames"] += 1
            frozen = self.last_gps.get(name)
            if frozen is None:  # no fix before the window: the receiver reports where it is, without a fix
                frozen = self.gps_values_now(name, s)
                self.last_gps[name] = frozen
            if name == GPS_FIX:
                return dict(frozen)
            return {**frozen, "fix_status": 0, "satellites": _NO_FIX_SATELLITES, "counter": self.gps_counter}
        values = self.gps_values_now(name, s)
        self.last_gps[name] = values
        if name == GPS_VELOCITY:
            return {**values, "fix_status": _FIX_STATUS_FIX, "satellites": _FIX_SATELLITES, "counter": self.gps_counter}
        jump_m = self.faults.gps_jump_north_m(t, self.gps_period_s)
        if jump_m:
            self.fault_counts["gps_jumps"] += 1
            lat, lon, _ = self.plane.to_geodetic(s.gps_east_m, s.gps_north_m + jump_m)
            return {"latitude_deg": lat, "longitude_deg": lon}
        return values

    def gps_values_now(self, name: str, s: SensorReadings) -> dict[str, float]:
        if name == GPS_FIX:
            lat, lon, _ = self.plane.to_geodetic(s.gps_east_m, s.gps_north_m)
            return {"latitude_deg": lat, "longitude_deg": lon}
        return {"velocity_east_mps": s.gps_velocity_east_mps, "velocity_north_mps": s.gps_velocity_north_mps}

    # --- records ----------------------------------------------------------

    def true_state(self, s: PlantState, stamp_ns: int) -> TrueStateRecord:
        lat, lon, _ = self.plane.to_geodetic(s.east_m, s.north_m)
        ve, vn = self.plant.ground_velocity_enu_mps()
        return TrueStateRecord(
            stamp_ns=stamp_ns, east_m=s.east_m, north_m=s.north_m, latitude_deg=lat, longitude_deg=lon,
            yaw_rad=s.yaw_rad, yaw_rate_rad_s=s.yaw_rate_rad_s, course_rad=math.atan2(vn, ve),
            speed_over_ground_mps=math.hypot(ve, vn), water_speed_mps=s.water_speed_mps, sway_mps=s.sway_mps,
            rudder_angle_rad=s.rudder_angle_rad, rudder_rate_rad_s=s.rudder_rate_rad_s, wind_speed_mps=s.wind_speed_mps,
        )

    def diagnostics(self) -> DiagnosticsReport:
        """The lockstep's, the actuator's, the wing's and the faults' counts now."""
        st, r, w = self.stats, self.receiver, self.wing_receiver
        values: dict[str, object] = {
            "lockstep": self.settings.lockstep, "sim_time_s": f"{self.time_s:.2f}", "gnc_steps": st.gnc_steps,
            "timeouts": st.timeouts, "resends": st.resends, "repeated_commands": st.repeats,
            "unmatched_commands": st.unmatched_commands,
            "wait_mean_ms": f"{1e3 * st.wait_total_s / max(st.gnc_steps, 1):.3f}",
            "wait_max_ms": f"{1e3 * st.wait_max_s:.3f}",
            "commands_accepted": r.accepted, "refused_checksum": r.refused_checksum,
            "refused_repeated_counter": r.refused_repeated, "refused_undecodable": r.refused_undecodable,
            "counter_jumps": r.counter_jumps, "actuator_timeouts": self.actuator.timeouts,
            "actuator_refused": self.actuator.refused, "actuator_status": int(self.actuator.status_at(self.time_s)),
            "wing_mode": self.wing.mode_at(self.time_s).name, "wing_timeouts": self.wing.timeouts,
            "wing_commands_accepted": w.accepted,
            "wing_refused": w.refused_checksum + w.refused_repeated + w.refused_undecodable,
            **{f"fault_{k}": v for k, v in self.fault_counts.items()},
        }
        level = 1 if st.timeouts or r.refused_checksum or r.refused_repeated or r.refused_undecodable else 0
        return DiagnosticsReport(stamp_ns=_ns(self.time_s), level=level,
                                 message="ok" if level == 0 else "commands missed or refused",
                                 values=tuple((k, str(v)) for k, v in values.items()))
