"""One GNC step of the line guidance, without ROS: fixes and samples in, track errors out.

:class:`GuidanceStep` is what the line_guidance node runs; the node only
converts messages to calls and :class:`GuidanceOutput` back to messages, owns
the timers and logs the notes of each output. It decides:

- which fix paces a step and which samples belong to it (:mod:`.pacing`,
  :mod:`.sample_sync`: by stamp, each sensor with its own age limit);
- whether the step's fix is used: a fix with status no-fix, a non-finite or
  out-of-range position, a fix the outlier gate refuses (:mod:`.fix_gate`)
  or no fix by its deadline makes the step dead-reckoned from the last good
  fix (:mod:`.dead_reckoning`): psi from the hull heading, the speed the
  water speed, `fix_lost_s` since the last good fix, valid while heading,
  rudder angle and water speed are fresh;
- the deadlines, by stamps: the expected pacing fix's deadline is
  :meth:`GuidanceStep.expected_ns` + `fix_timeout_s`; past it
  (:meth:`GuidanceStep.fix_deadline`) the step goes at the expected stamp
  without a fix, and a fix stamped past a deadline that has not fired yet
  first has those steps taken (at most :data:`MAX_CATCH_UP_STEPS`: a clock
  jump);
- the same fix again (a lockstep simulator resending a step) gets no new
  step: the caller repeats its last answer;
- a new mission (:meth:`GuidanceStep.offer_mission`, from any thread) is
  taken in force at the next step, which carries it in its output.

Threading contract: :meth:`GuidanceStep.request_mission`,
:meth:`GuidanceStep.offer_mission`, :meth:`GuidanceStep.build_mission` and
:meth:`GuidanceStep.check_line_count` may be called from any thread; every
other method from one thread at a time (the node's executor).
"""

from __future__ import annotations

import enum
import math
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..model import Normalization, SpeedNormalization
from .dead_reckoning import DeadReckoner, DeadReckoningError
from .fix_gate import FixGate, GateDecision, horizontal_sigma_m
from .guidance import Mission, Phase, TrackError, course_over_ground, invalid_track_error, track_error
from .mission import (
    MAX_LINE_LENGTH_M,
    MAX_LINES,
    MissionError,
    MissionReply,
    RequestedLine,
    check_mission,
    requested_lines,
)
from .pacing import FixPacer
from .sample_sync import FixSynchronizer, SensorBuffer, StepInputs

__all__ = ["PositionSource", "GuidanceSettings", "GuidanceOutput", "FixOutcome", "GuidanceStep", "VELOCITY", "RUDDER",
           "HEADING", "WATER", "MAX_CATCH_UP_STEPS", "GATE_DECISIONS_KEPT"]

VELOCITY, RUDDER, HEADING, WATER = "GPS velocity", "rudder angle", "heading", "water speed"
"""The sensors of a step, by the names their problems are reported with."""

GATE_DECISIONS_KEPT = 8
"""The outlier gate's decisions kept by fix stamp until their step uses them."""

MAX_CATCH_UP_STEPS = 10
"""At most this many missed deadlines are made up for when a fix comes far past them (a clock jump: the fix paces)."""


class PositionSource(enum.IntEnum):
    """Where a step's position comes from; values match atlantis_msgs/TrackError.position_source."""

    GPS = 0
    DEAD_RECKONING = 1


def _parameter(parameters: Mapping[str, Any], name: str) -> Any:
    try:
        return parameters[name]
    except KeyError:
        raise ValueError(f"the guidance's parameters have no {name}; it has {sorted(parameters)}") from None


@dataclass(frozen=True)
class GuidanceSettings:
    """What a live set of the line_guidance node's parameters changes in a running :class:`GuidanceStep`.

    `normalization`: the speed normalization of the track error (eq. 26-27);
    `min_course_speed_mps`: below it the heading replaces the GPS course;
    `turn_capture_rad`: a turn ends when the azimuth error to the next line is
    within it; `fix_timeout_s`: a step goes without a fix this long after the
    expected pacing fix; the outlier gate's `max_speed_mps`,
    `outlier_sigma_factor`, `navigation_sigma_m`, `outlier_reaccept_count`
    (:class:`.fix_gate.FixGate`); `default_fix_sigma_m`: the horizontal sigma
    of a fix without a covariance.

    Raises
    ------
    ValueError
        Values the gate or the step refuses (the message names them).
    """

    normalization: SpeedNormalization
    min_course_speed_mps: float
    turn_capture_rad: float
    fix_timeout_s: float
    max_speed_mps: float
    outlier_sigma_factor: float
    navigation_sigma_m: float
    outlier_reaccept_count: int
    default_fix_sigma_m: float

    def __post_init__(self) -> None:
        self.fix_gate()  # the gate's own checks
        for name in ("fix_timeout_s", "default_fix_sigma_m", "turn_capture_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive; found {value!r}")
        if not (math.isfinite(self.min_course_speed_mps) and self.min_course_speed_mps >= 0):
            raise ValueError(f"min_course_speed_mps must be >= 0; found {self.min_course_speed_mps!r}")

    def fix_gate(self) -> FixGate:
        """A new outlier gate with these thresholds."""
        return FixGate(max_speed_mps=self.max_speed_mps, sigma_factor=self.outlier_sigma_factor,
                       navigation_sigma_m=self.navigation_sigma_m, reaccept_count=self.outlier_reaccept_count)

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> GuidanceSettings:
        """The live settings of the line_guidance node's parameter values (name -> value, ROS units: degrees).

        Raises
        ------
        ValueError
            A parameter missing, a normalization that is not exact, paper or none, or values refused.
        """
        p = parameters
        name = _parameter(p, "normalization")
        try:
            kind = Normalization[str(name).upper()]
        except KeyError as exc:
            raise ValueError(f"parameter normalization must be exact, paper or none; found {name!r}") from exc
        return cls(normalization=SpeedNormalization(kind, _parameter(p, "speed_floor_mps")),
                   min_course_speed_mps=_parameter(p, "min_course_speed_mps"),
                   turn_capture_rad=math.radians(_parameter(p, "turn_capture_deg")),
                   fix_timeout_s=_parameter(p, "fix_timeout_s"), max_speed_mps=_parameter(p, "max_speed_mps"),
                   outlier_sigma_factor=_parameter(p, "outlier_sigma_factor"),
                   navigation_sigma_m=_parameter(p, "navigation_sigma_m"),
                   outlier_reaccept_count=_parameter(p, "outlier_reaccept_count"),
                   default_fix_sigma_m=_parameter(p, "default_fix_sigma_m"))


@dataclass(frozen=True)
class GuidanceOutput:
    """One step's track error and what the caller reports with it.

    `stamp_ns`: the fix's (the expected one for a step without a fix);
    `reason`: why the record is invalid ("" when valid); `source`, `fix_lost_s`
    (s since the last good fix), `yaw_rate_rad_s` (the heading sample's, 0 when
    none), `normalization` (the kind the record is normalized with),
    `outliers_rejected` (the gate's count so far): the message's fields.
    Notes: `mission`: the mission this step took in force (publish it), None
    when unchanged; `dead_reckoning_started`: the fix's problems when this
    step starts a run of dead-reckoned steps ("" otherwise);
    `dead_reckoning_ended_s`: the length of the run of dead reckoning this
    good fix ends, s (None otherwise).
    """

    stamp_ns: int
    record: TrackError
    reason: str
    source: PositionSource
    fix_lost_s: float
    yaw_rate_rad_s: float
    normalization: Normalization
    outliers_rejected: int
    mission: Mission | None = None
    dead_reckoning_started: str = ""
    dead_reckoning_ended_s: float | None = None


@dataclass(frozen=True)
class FixOutcome:
    """What one fix made of the guidance: the steps it made ready and what to report.

    `repeat`: the fix of the last step again; the caller repeats its last
    answer and nothing else happened. `caught_up`: steps of deadlines the fix
    is stamped past, taken first; `gate`: the outlier gate's decision on it
    (None: not checked: no fix, or a position out of range); `refused`: a fix
    stamped at or before the newest one (counted by the synchronizer; the
    caller arms no deadline); `steps`: the steps it made ready (0, 1 or 2).
    """

    repeat: bool = False
    caught_up: tuple[GuidanceOutput, ...] = ()
    gate: GateDecision | None = None
    refused: bool = False
    steps: tuple[GuidanceOutput, ...] = ()


def _usable_position(latitude_deg: float, longitude_deg: float) -> bool:
    return math.isfinite(latitude_deg) and math.isfinite(longitude_deg) and abs(latitude_deg) <= 90 and abs(longitude_deg) <= 180


@dataclass(frozen=True)
class _Result:
    record: TrackError
    reason: str
    source: PositionSource = PositionSource.GPS
    fix_lost_s: float = 0.0
    started: str = ""
    ended_s: float | None = None


class GuidanceStep:
    """Fixes and samples in stamp order per sensor; each call returns the steps it made ready.

    Build it with :meth:`from_parameters` (the node's parameter values) or
    from its parts; `mission` is the one in force at start (None: none; the
    steps are invalid, "no mission", until one is offered). See the module
    docstring for what it decides and its threading contract.
    """

    def __init__(self, settings: GuidanceSettings, *, synchronizer: FixSynchronizer, dead_reckoner: DeadReckoner,
                 mission: Mission | None = None, max_lines: int = MAX_LINES,
                 max_line_length_m: float = MAX_LINE_LENGTH_M) -> None:
        missing = {VELOCITY, RUDDER, HEADING, WATER} - set(synchronizer.buffers)
        if missing:
            raise ValueError(f"the synchronizer needs the buffers {sorted(missing)}; it has {sorted(synchronizer.buffers)}")
        self.sync = synchronizer
        self.dead_reckoner = dead_reckoner
        self.max_lines, self.max_line_length_m = max_lines, max_line_length_m
        self.mission = mission
        self.gate = settings.fix_gate()
        self.configure(settings)
        self._lock = threading.Lock()
        self._offered: Mission | None = None
        self.gate_decisions: dict[int, GateDecision] = {}  # by fix stamp, until its step uses it
        self.last_stamp_ns: int | None = None  # of the last step (a fix with this stamp again is a repeat)
        self.repeats = 0
        self.dead_reckoned_steps = 0
        self.reckoning_since_ns: int | None = None  # first step of the current run of dead-reckoned ones

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> GuidanceStep:
        """The step of the line_guidance node's parameter values (name -> value, ROS units).

        The live ones through :meth:`GuidanceSettings.from_parameters`; the
        read-only ones build the synchronizer (`gnc_period_s`,
        `pace_tolerance_s`, `sample_tolerance_s`, the `*_max_age_s`,
        `frozen_after_s`), the dead reckoner (`dead_reckoning_max_gap_s`) and the
        mission at start (`lines`, 4 numbers per line, [0.0] for none; `loop`;
        checked with `max_lines`, `max_line_length_m`).

        Raises
        ------
        ValueError
            A parameter missing, or values refused (the message names them).
        """
        p = parameters
        settings = GuidanceSettings.from_parameters(p)
        max_lines, max_length_m = _parameter(p, "max_lines"), _parameter(p, "max_line_length_m")
        mission = None
        flat = [float(v) for v in _parameter(p, "lines")]
        if flat != [0.0]:
            if len(flat) % 4:
                raise ValueError(f"parameter lines needs 4 numbers per line (lat_a, lon_a, lat_b, lon_b); found {len(flat)}")
            loop = _parameter(p, "loop")
            try:
                lines = check_mission([(i + 1, *flat[4 * i:4 * i + 4]) for i in range(len(flat) // 4)], loop=loop,
                                      max_lines=max_lines, max_line_length_m=max_length_m)
            except MissionError as exc:
                raise ValueError(f"parameter lines: {exc}") from exc
            mission = Mission(lines, loop=loop, turn_capture_rad=settings.turn_capture_rad)
        frozen_s = _parameter(p, "frozen_after_s")
        sync = FixSynchronizer(
            FixPacer(_parameter(p, "gnc_period_s"), _parameter(p, "pace_tolerance_s")),
            [SensorBuffer(VELOCITY, _parameter(p, "velocity_max_age_s")),
             SensorBuffer(RUDDER, _parameter(p, "rudder_max_age_s"), frozen_s),
             SensorBuffer(HEADING, _parameter(p, "heading_max_age_s"), frozen_s, frozen_fields=1),
             SensorBuffer(WATER, _parameter(p, "water_speed_max_age_s"))],
            tolerance_s=_parameter(p, "sample_tolerance_s"), fix_only=(VELOCITY,), optional=(WATER,),
        )
        gap_s = _parameter(p, "dead_reckoning_max_gap_s")
        reckoner = DeadReckoner(heading_max_gap_s=gap_s, speed_max_gap_s=gap_s)
        return cls(settings, synchronizer=sync, dead_reckoner=reckoner, mission=mission, max_lines=max_lines,
                   max_line_length_m=max_length_m)

    def configure(self, settings: GuidanceSettings) -> None:
        """Put live settings in force from the next step; the gate keeps its history, the mission its progress."""
        self.settings = settings
        self.fix_timeout_ns = round(settings.fix_timeout_s * 1e9)
        if self.mission is not None:
            self.mission.turn_capture_rad = settings.turn_capture_rad
        gate = self.gate
        gate.max_speed_mps, gate.sigma_factor = float(settings.max_speed_mps), float(settings.outlier_sigma_factor)
        gate.navigation_sigma_m, gate.reaccept_count = float(settings.navigation_sigma_m), settings.outlier_reaccept_count

    # --- missions (any thread) -------------------------------------------------

    def check_line_count(self, count: int) -> None:
        """Refuse a request of more than `max_lines` lines before its lines are read (MissionError)."""
        if count > self.max_lines:
            raise MissionError(f"a mission may have at most {self.max_lines} lines; found {count}")

    def build_mission(self, lines: Sequence[tuple[int, float, float, float, float]], *, loop: bool) -> Mission:
        """A mission request (id, lat_a, lon_a, lat_b, lon_b per line) checked completely (MissionError: refused)."""
        self.check_line_count(len(lines))
        checked = check_mission(lines, loop=loop, max_lines=self.max_lines, max_line_length_m=self.max_line_length_m)
        return Mission(checked, loop=loop, turn_capture_rad=self.settings.turn_capture_rad)

    def request_mission(self, lines: Sequence[RequestedLine], *, loop: bool) -> MissionReply:
        """A SetMission request answered: its count checked before any line is read, then every line checked and
        the mission built (:meth:`build_mission`) and offered (:meth:`offer_mission`); refused (nothing offered)
        on a :class:`MissionError`, whose message the reply carries."""
        try:
            self.check_line_count(len(lines))  # before a line of a huge request is read
            mission = self.build_mission(requested_lines(lines), loop=loop)
        except MissionError as exc:
            return MissionReply.refusal(exc)
        self.offer_mission(mission)
        return MissionReply.acceptance(mission)

    def offer_mission(self, mission: Mission) -> None:
        """`mission` in force from the next step (a later offer before it replaces this one)."""
        with self._lock:
            self._offered = mission

    @property
    def offered(self) -> Mission | None:
        """The mission offered and not yet in force."""
        with self._lock:
            return self._offered

    def _take_offered(self) -> Mission | None:
        with self._lock:
            mission, self._offered = self._offered, None
        return mission

    # --- fixes, samples and deadlines in, steps out ------------------------------

    def fix(self, stamp_ns: int, latitude_deg: float, longitude_deg: float, *, fix_ok: bool,
            position_covariance_m2: Sequence[float] | None) -> FixOutcome:
        """A GPS fix (`fix_ok`: its status is a fix; `position_covariance_m2`: its ENU covariance, None when unknown)."""
        if self.last_stamp_ns is not None and stamp_ns == self.last_stamp_ns:
            self.repeats += 1
            return FixOutcome(repeat=True)
        caught_up = self._catch_up(stamp_ns)
        default_sigma_m = self.settings.default_fix_sigma_m
        sigma_m = default_sigma_m if position_covariance_m2 is None else \
            horizontal_sigma_m(list(position_covariance_m2), default_sigma_m)
        if self.sync.last_fix_ns is not None and stamp_ns <= self.sync.last_fix_ns:
            self.sync.fix(stamp_ns, latitude_deg, longitude_deg, fix_ok, sigma_m)  # refused and counted there
            return FixOutcome(caught_up=caught_up, refused=True)
        decision = None
        if fix_ok and _usable_position(latitude_deg, longitude_deg):
            # every fix through the gate in stamp order (a topic's fixes arrive in order), pacing or not
            decision = self.gate.check(stamp_ns, latitude_deg, longitude_deg, sigma_m)
            self.gate_decisions[stamp_ns] = decision
            while len(self.gate_decisions) > GATE_DECISIONS_KEPT:
                del self.gate_decisions[next(iter(self.gate_decisions))]
        ready = self.sync.fix(stamp_ns, latitude_deg, longitude_deg, fix_ok, sigma_m)
        return FixOutcome(caught_up=caught_up, gate=decision, steps=tuple(self._step(i) for i in ready))

    def velocity(self, stamp_ns: int, east_mps: float, north_mps: float) -> list[GuidanceOutput]:
        """A GPS velocity sample (ENU, m/s); the step it made ready, if any."""
        return self._sample(VELOCITY, stamp_ns, (east_mps, north_mps))

    def rudder_angle(self, stamp_ns: int, angle_rad: float) -> list[GuidanceOutput]:
        """A rudder-angle sample (rad); the step it made ready, if any."""
        return self._sample(RUDDER, stamp_ns, (angle_rad,))

    def heading(self, stamp_ns: int, yaw_rad: float, yaw_rate_rad_s: float) -> list[GuidanceOutput]:
        """A hull-heading sample (ENU yaw, rad; its rate, rad/s), also for the dead reckoning; the step it made ready."""
        self.dead_reckoner.add_heading(stamp_ns, yaw_rad, yaw_rate_rad_s)
        return self._sample(HEADING, stamp_ns, (yaw_rad, yaw_rate_rad_s))

    def water_speed(self, stamp_ns: int, speed_mps: float) -> list[GuidanceOutput]:
        """A water-speed sample (m/s), also for the dead reckoning; the step it made ready, if any."""
        self.dead_reckoner.add_speed(stamp_ns, speed_mps)
        return self._sample(WATER, stamp_ns, (speed_mps,))

    def _sample(self, name: str, stamp_ns: int, value: tuple[float, ...]) -> list[GuidanceOutput]:
        inputs = self.sync.sample(name, stamp_ns, value)
        return [] if inputs is None else [self._step(inputs)]

    def pending_ns(self) -> int | None:
        """Stamp of the paced step waiting for its samples (the caller's wait is armed for it), None when none."""
        return None if self.sync.pending is None else self.sync.pending[0]

    def sample_wait_expired(self, pending_ns: int | None) -> GuidanceOutput | None:
        """The wait for the samples of the step at `pending_ns` is over: that step with what there is (counted as
        forced); None when that step is no longer pending (the caller waits for the one that is)."""
        if pending_ns is None or self.pending_ns() != pending_ns:
            return None
        return self._step(self.sync.complete(forced=True))

    def expected_ns(self) -> int | None:
        """Stamp of the next expected pacing fix (its deadline is this + `fix_timeout_s`), None before the first."""
        return self.sync.pacer.expected_ns()

    def fix_deadline(self, expected_ns: int | None, now_ns: int) -> list[GuidanceOutput] | None:
        """The deadline of the expected fix `expected_ns` came at `now_ns`: the step at that stamp without a fix
        (with a pending one completed first); None when it no longer applies: a fix paced a step meanwhile, or
        `now_ns` is before the deadline (a clock gone back): wait for the next one."""
        if expected_ns is None or self.expected_ns() != expected_ns or now_ns < expected_ns + self.fix_timeout_ns:
            return None
        return [self._step(i) for i in self.sync.missing_fix()]

    def _catch_up(self, fix_stamp_ns: int) -> tuple[GuidanceOutput, ...]:
        """A fix stamped past the deadline of an expected one that has not fired yet: those steps first."""
        out: list[GuidanceOutput] = []
        for _ in range(MAX_CATCH_UP_STEPS):
            expected = self.expected_ns()
            if expected is None or fix_stamp_ns <= expected + self.fix_timeout_ns:
                break
            out += [self._step(i) for i in self.sync.missing_fix()]
        return tuple(out)

    # --- one step ----------------------------------------------------------------

    def _step(self, inputs: StepInputs) -> GuidanceOutput:
        taken = self._take_offered()
        if taken is not None:
            self.mission = taken
        heading = inputs.values[HEADING]
        yaw_rate = heading[1] if heading is not None else 0.0
        result = self._compute(inputs)
        self.last_stamp_ns = inputs.stamp_ns
        return GuidanceOutput(inputs.stamp_ns, result.record, result.reason, result.source, result.fix_lost_s, yaw_rate,
                              self.settings.normalization.kind, self.gate.rejected, taken, result.started,
                              result.ended_s)

    def _compute(self, inputs: StepInputs) -> _Result:
        """The track error of one step: from its fix, or dead-reckoned when the fix is unusable."""
        if self.mission is None:
            return _Result(invalid_track_error(0, Phase.DONE), "no mission")
        sensor_problems = inputs.sensor_problems
        fix_problems = [p for p in inputs.problems if p not in sensor_problems.values()]
        if not fix_problems:
            decision = self.gate_decisions.pop(inputs.stamp_ns, None)
            if decision is None:
                fix_problems = ["fix position out of range"]
            elif decision.accepted:
                return self._from_fix(self.mission, inputs)
            else:
                fix_problems = [decision.reason]
        return self._dead_reckoned(self.mission, inputs, fix_problems)

    def _from_fix(self, mission: Mission, inputs: StepInputs) -> _Result:
        self.dead_reckoner.anchor(inputs.stamp_ns, inputs.latitude_deg, inputs.longitude_deg)
        ended_s = None
        if self.reckoning_since_ns is not None:
            ended_s = (inputs.stamp_ns - self.reckoning_since_ns) / 1e9
            self.reckoning_since_ns = None
        if inputs.problems:
            step = mission.step()
            return _Result(invalid_track_error(step.line.line_id if step.line else 0, step.phase), "; ".join(inputs.problems),
                           ended_s=ended_s)
        velocity, rudder, heading = (inputs.values[n] for n in (VELOCITY, RUDDER, HEADING))
        if velocity is None or rudder is None or heading is None:  # listed in inputs.problems already
            raise RuntimeError("a valid step without all its samples")
        s = self.settings
        lat, lon = inputs.latitude_deg, inputs.longitude_deg
        ve, vn = velocity
        course = course_over_ground(ve, vn, heading_rad=heading[0], min_course_speed_mps=s.min_course_speed_mps)
        step = mission.update(latitude_deg=lat, longitude_deg=lon, course_rad=math.nan if course is None else course)
        if step.line is None:
            return _Result(invalid_track_error(0, Phase.DONE), "mission done", ended_s=ended_s)
        record = track_error(
            step.line, latitude_deg=lat, longitude_deg=lon, velocity_east_mps=ve, velocity_north_mps=vn,
            rudder_angle_rad=rudder[0], normalization=s.normalization, heading_rad=heading[0],
            min_course_speed_mps=s.min_course_speed_mps, phase=step.phase, turn_direction=step.turn_direction,
        )
        return _Result(record, "" if record.valid else "no course (too slow and no heading) or non-finite values",
                       ended_s=ended_s)

    def _dead_reckoned(self, mission: Mission, inputs: StepInputs, fix_problems: list[str]) -> _Result:
        """A step without a usable fix: the position dead-reckoned since the last good fix, psi from the heading."""
        dr = PositionSource.DEAD_RECKONING
        anchor = self.dead_reckoner.anchor_ns
        lost_s = 0.0 if anchor is None else (inputs.stamp_ns - anchor) / 1e9
        sp = inputs.sensor_problems
        problems = fix_problems + [sp[n] for n in (RUDDER, HEADING, WATER) if n in sp]
        rudder, heading, water = (inputs.values[n] for n in (RUDDER, HEADING, WATER))
        mission_step = mission.step()
        line_id = mission_step.line.line_id if mission_step.line else 0
        if len(problems) > len(fix_problems) or rudder is None or heading is None or water is None:
            return _Result(invalid_track_error(line_id, mission_step.phase), "; ".join(problems), dr, lost_s)
        try:
            position = self.dead_reckoner.position(inputs.stamp_ns)
        except DeadReckoningError as exc:
            return _Result(invalid_track_error(line_id, mission_step.phase),
                           "; ".join([*fix_problems, f"no dead reckoning: {exc}"]), dr, lost_s)
        started = ""
        if self.reckoning_since_ns is None:
            self.reckoning_since_ns = inputs.stamp_ns
            started = "; ".join(fix_problems)
        self.dead_reckoned_steps += 1
        s = self.settings
        yaw, speed = heading[0], water[0]
        step = mission.update(latitude_deg=position.latitude_deg, longitude_deg=position.longitude_deg, course_rad=yaw)
        if step.line is None:
            return _Result(invalid_track_error(0, Phase.DONE), "mission done", dr, position.fix_lost_s, started)
        record = track_error(
            step.line, latitude_deg=position.latitude_deg, longitude_deg=position.longitude_deg,
            velocity_east_mps=speed * math.cos(yaw), velocity_north_mps=speed * math.sin(yaw), rudder_angle_rad=rudder[0],
            normalization=s.normalization, heading_rad=yaw, min_course_speed_mps=s.min_course_speed_mps,
            phase=step.phase, turn_direction=step.turn_direction,
        )
        return _Result(record, "" if record.valid else "non-finite dead-reckoned values", dr, position.fix_lost_s, started)
