"""The controller's per-step logic, without ROS: one decision per track error, by its stamp.

Each track error (stamped with the time of the fix it came from) gives one
command: the LQG's (eq. 30-31), an open-loop turn between lines, or the hold
(rate 0) with the reason. The estimator follows time, not messages:

- the number of GNC periods between two stamps is counted; for each period
  with no measurement (a sample lost, or one that was invalid and held) the
  estimate is predicted with the command that was actually in force then
  (the last one sent, as the actuator keeps slewing at it until its own
  timeout; after that, 0), never frozen;
- a stamp equal to or older than the last one is refused and counted (no
  command for it);
- after more than `max_gap_periods` periods without a measurement, and at a
  new line or the end of a turn, the estimator is reset (a rudder-trim
  disturbance estimate is kept);
- large signals (an intercept from metres off the line): by default the
  reference governor of :mod:`.governor` shapes the cross-track the LQR
  closes (r from the measured offset monotone to 0, as fast as the
  predicted loop keeps the rate, rudder-angle and azimuth limits; the plain
  LQR once r = 0); the estimator runs on the measurement in the reference's
  coordinates, its innovation that of the true fix, so nothing is held for
  it. With `governor.enabled` False, today's clip: the cross-track scaled
  down to `cross_track_limit_m`, the disturbance estimates frozen while
  clipped;
- with disturbance states (core.control.disturbance), the estimator
  propagates with the rate that moved the rudder (inside
  LqgController.step), and the estimates stay as they are through a
  prediction: no wind-up through holds, turns, gaps or saturated transients.

Failsafes: a track error the loop cannot use
gives the hold (rate 0, the estimator predicting) for up to
`max_gap_periods` periods, then the safe command (MODE_SAFE: the bridge
centres the rudder at a bounded rate; the wing feathered); mission end is
the safe command and the wing feathered; a dead-reckoned track error
(position source DEAD_RECKONING) runs the stages of the
:class:`.failsafe.FailsafePolicy` by its `fix_lost_s`: the LQG on the
dead-reckoned cross-track (the estimator keeps running on it), the heading
hold (:mod:`.heading_hold`, the estimator reset), the safe command. When
the fix comes back after dead reckoning the estimator is kept if the first
GPS innovation is within the gate, else reset onto the fix; after the
heading hold or the safe command it starts afresh.

Innovation gating (:mod:`.innovation_gate`): once the estimator has
converged (`max_consecutive` unclipped innovations within the bounds in a
row since its last reset), an output whose innovation is beyond its bound
is not used: it is replaced by its prediction, and the other outputs update
the estimate as usual (a position outlier leaves the azimuth and rudder
corrections in; skipping the whole update moved the rudder by up to 1.9 deg,
this by up to 0.7 deg); `max_consecutive` gated steps in a row are a real
change and reset the estimator onto the measurement. The fix back after
dead reckoning is kept rather than reset when it agrees: measured after 5 s
losses, a forced reset gave a larger return transient (1.87 against 1.73 m,
rudder steps 5.0 against 4.1 deg).

:class:`ControlLoop` is what the lqg_controller node adapts; it is tested
here without rclpy.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from ..common import DesignError, FloatArray
from ..failsafe import (
    Failsafe,
    FailsafePolicy,
    GateResult,
    HeadingHold,
    HeadingHoldSettings,
    InnovationGate,
    WingMode,
    wing_mode,
)
from ..model import Normalization
from ..navigation import Phase, PositionSource, TrackError, turn_rate_command
from .disturbance import Disturbance
from .governor import GovernorSettings, ReferenceGovernor
from .kinematic import PAPER_LEVER_M
from .lqg import ControllerDesign, ControllerKind, LqgController, TrackErrorValues, lqg_step, measurement

__all__ = ["CommandKind", "LoopStatus", "PositionSource", "ControlInput", "ControlDecision", "LoopCounters", "LoopSettings",
           "ControlLoop"]


class CommandKind(enum.IntEnum):
    """Values match atlantis_msgs/RudderCommand.mode."""

    CONTROL = 0
    HOLD = 1
    OPEN_LOOP = 2
    SAFE = 3


class LoopStatus(enum.IntEnum):
    """Values match atlantis_msgs/ControllerState.status."""

    ACTIVE = 0
    HOLD = 1
    RESET = 2


@dataclass(frozen=True)
class ControlInput:
    """What the loop reads of one track error (atlantis_msgs/TrackError), stamp in ns."""

    stamp_ns: int
    valid: bool
    phase: Phase
    line_id: int
    normalization: int
    cross_track_m: float
    azimuth_error_rad: float
    rudder_angle_rad: float
    cross_track_normalized: float = 0.0
    azimuth_error_normalized: float = 0.0
    turn_direction: float = 0.0
    invalid_reason: str = ""
    position_source: int = PositionSource.GPS
    fix_lost_s: float = 0.0
    yaw_rate_rad_s: float = 0.0
    speed_mps: float = 0.0
    normalization_speed_mps: float = 0.0
    """V_n of the normalized outputs, m/s; 0 (unknown) converts the innovation to physical units with 1 m/s."""

    @classmethod
    def from_track_error(cls, e: TrackError, stamp_ns: int, *, line_id: int, normalization: int) -> ControlInput:
        """The input of a guidance-core track error (an offline loop's), stamped `stamp_ns` (GPS position source)."""
        return cls(stamp_ns=stamp_ns, valid=e.valid, phase=e.phase, line_id=line_id, normalization=normalization,
                   cross_track_m=e.cross_track_m, azimuth_error_rad=e.azimuth_error_rad,
                   rudder_angle_rad=e.rudder_angle_rad, cross_track_normalized=e.cross_track_normalized,
                   azimuth_error_normalized=e.azimuth_error_normalized, speed_mps=e.speed_mps,
                   normalization_speed_mps=e.normalization_speed_mps)


@dataclass(frozen=True)
class ControlDecision:
    """The command of one step and what the controller did (for ControllerState)."""

    stamp_ns: int
    rudder_rate_rad_s: float
    kind: CommandKind
    status: LoopStatus
    message: str
    saturated: bool = False
    y: FloatArray | None = None
    x_hat: FloatArray | None = None
    innovation: FloatArray | None = None
    predicted_periods: int = 0
    failsafe: Failsafe = Failsafe.NONE
    failsafe_reason: str = ""
    gated: bool = False
    disturbances_frozen: bool = False
    """The disturbance estimates were held this step (LqgStepResult.disturbances_frozen; False without a step)."""
    reference: float = 0.0
    """The governor's cross-track reference r, model units (0: the plain LQR, or no governor)."""

    @property
    def wing(self) -> WingMode:
        """The wing command that goes with this step (feathered while the rudder is centred)."""
        return wing_mode(self.failsafe)


@dataclass
class LoopCounters:
    steps: int = 0
    holds: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    gaps: int = 0
    predicted_periods: int = 0
    resets: int = 0
    turns: int = 0
    safe: int = 0
    gated: int = 0
    gate_resets: int = 0
    heading_hold_steps: int = 0
    dead_reckoning_steps: int = 0
    hold_reasons: dict[str, int] = field(default_factory=dict)


def _parameter(parameters: Mapping[str, Any], name: str) -> Any:
    try:
        return parameters[name]
    except KeyError:
        raise ValueError(f"the controller's parameters have no {name}; it has {sorted(parameters)}") from None


@dataclass(frozen=True)
class LoopSettings:
    """What a live set of the lqg_controller node's parameters changes in a running :class:`ControlLoop`.

    Built from the parameter values by name (ROS units: degrees where the name
    says `_deg`), checked as the loop checks them at start; in force from the
    next step (:meth:`ControlLoop.configure`).
    """

    cross_track_limit_m: float
    turn_rudder_angle_rad: float
    stale_after_s: float
    max_gap_periods: int
    failsafe: FailsafePolicy
    innovation_gate: InnovationGate
    rudder_trim_time_constant_s: float
    governor: GovernorSettings = GovernorSettings()

    def __post_init__(self) -> None:
        if isinstance(self.max_gap_periods, bool) or not isinstance(self.max_gap_periods, int):
            raise ValueError(f"max_gap_periods must be an integer; found {self.max_gap_periods!r}")
        if self.max_gap_periods < 0:
            raise ValueError(f"max_gap_periods must be >= 0; found {self.max_gap_periods}")
        for name in ("cross_track_limit_m", "stale_after_s", "rudder_trim_time_constant_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive; found {value!r}")
        if not math.isfinite(self.turn_rudder_angle_rad):
            raise ValueError(f"turn_rudder_angle_rad must be finite; found {self.turn_rudder_angle_rad!r}")

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> LoopSettings:
        """The live settings of the lqg_controller node's parameter values (name -> value).

        Raises
        ------
        ValueError
            A parameter missing, or values the loop refuses; the message names them (the failsafe stages:
            ``parameters on_fix_lost, dead_reckoning_max_s, heading_hold_max_s: ...``).
        """
        p = parameters
        stages = {name: _parameter(p, name) for name in ("on_fix_lost", "dead_reckoning_max_s", "heading_hold_max_s")}
        try:
            policy = FailsafePolicy(**stages)
        except ValueError as exc:
            raise ValueError(f"parameters on_fix_lost, dead_reckoning_max_s, heading_hold_max_s: {exc}") from exc
        gate = InnovationGate(cross_track_m=_parameter(p, "innovation_gate_cross_track_m"),
                              azimuth_rad=math.radians(_parameter(p, "innovation_gate_azimuth_deg")),
                              max_consecutive=_parameter(p, "innovation_gate_max_consecutive"))
        return cls(cross_track_limit_m=_parameter(p, "cross_track_limit_m"),
                   turn_rudder_angle_rad=math.radians(_parameter(p, "turn_rudder_angle_deg")),
                   stale_after_s=_parameter(p, "stale_after_s"), max_gap_periods=_parameter(p, "max_gap_periods"),
                   failsafe=policy, innovation_gate=gate,
                   rudder_trim_time_constant_s=_parameter(p, "rudder_trim_time_constant_s"),
                   governor=GovernorSettings.from_parameters(p))


class ControlLoop:
    """Track errors in, one :class:`ControlDecision` each (None for a refused stamp).

    `heading_hold` is designed on the controller's model and rate limit
    (:meth:`.heading_hold.HeadingHoldSettings.design`); where the model gives
    no yaw lever and none is set, the paper's 3.62 m, said in
    `heading_hold_note`. `rudder_trim_time_constant_s` is the averaging time
    of the rudder angle on GPS tracking that the heading hold feeds forward.
    Every keyword is a parameter of the lqg_controller node of the same name
    (a dataclass's fields prefixed with the keyword: `heading_hold_damping_ratio`);
    :meth:`from_parameters` builds the loop from those values, as the node and
    the replay tool do.
    """

    def __init__(self, design: ControllerDesign, *, cross_track_limit_m: float = 5.0,
                 turn_rudder_angle_rad: float = math.radians(15.0), stale_after_s: float = 0.5,
                 max_gap_periods: int = 3, actuator_timeout_s: float = 0.3,
                 failsafe: FailsafePolicy | None = None, heading_hold: HeadingHoldSettings | None = None,
                 innovation_gate: InnovationGate | None = None, rudder_trim_time_constant_s: float = 20.0,
                 governor: GovernorSettings | None = None) -> None:
        if not (math.isfinite(actuator_timeout_s) and actuator_timeout_s > 0):
            raise ValueError(f"actuator_timeout_s must be positive; found {actuator_timeout_s!r}")
        settings = LoopSettings(cross_track_limit_m=cross_track_limit_m, turn_rudder_angle_rad=turn_rudder_angle_rad,
                                stale_after_s=stale_after_s, max_gap_periods=max_gap_periods,
                                failsafe=failsafe or FailsafePolicy(), innovation_gate=innovation_gate or InnovationGate(),
                                rudder_trim_time_constant_s=rudder_trim_time_constant_s,
                                governor=governor or GovernorSettings())
        self.design = design
        self.governor: ReferenceGovernor | None = None
        self.controller = LqgController(design)
        names = design.augmentation.names if design.augmentation is not None else ()
        self.kept_disturbances = tuple(n for n in names if n == Disturbance.RUDDER_TRIM.value)
        self.dt_s = design.model.dt_s
        self.dt_ns = round(self.dt_s * 1e9)
        self.limit = design.rudder_rate_limit_rad_s
        self.actuator_timeout_s = actuator_timeout_s
        self.normalized = int(design.model.normalization) != 0
        self.configure(settings)
        self.heading_hold_note = ""
        settings_hold = heading_hold or HeadingHoldSettings()
        try:
            self.heading_hold: HeadingHold = settings_hold.design(design.model, rudder_rate_limit_rad_s=self.limit)
        except DesignError as exc:
            if settings_hold.lever_m > 0:
                raise
            self.heading_hold_note = f"{exc}; the heading hold uses the paper's lever {PAPER_LEVER_M} m"
            self.heading_hold = dataclasses.replace(settings_hold, lever_m=PAPER_LEVER_M).design(
                design.model, rudder_rate_limit_rad_s=self.limit)
        self.counters = LoopCounters()
        self.last_stamp_ns: int | None = None
        self.last_sent_rad_s = 0.0
        self.active = False  # the estimator runs on the current line
        self.unmeasured_periods = 0
        self.unusable_periods = 0  # periods since the last usable track error (gaps and invalid ones)
        self.line_id = -1
        self.phase = Phase.DONE
        self.last_reset_reason = ""
        self.started = False  # the estimator has run at least once
        self.rudder_trim_rad: float | None = None
        self.on_dead_reckoning = False  # the estimator's last update was on a dead-reckoned track error
        self.gate_ready_steps = 0  # accepted, unclipped innovations within the gate in a row since the last reset
        self.gated_in_row = 0

    @classmethod
    def from_parameters(cls, design: ControllerDesign, parameters: Mapping[str, Any]) -> ControlLoop:
        """The loop of the lqg_controller node's parameter values (name -> value, ROS units), for `design`.

        The live ones through :meth:`LoopSettings.from_parameters`; the read-only ones are
        `actuator_timeout_s` and the `heading_hold_*` design settings.

        Raises
        ------
        ValueError
            A parameter missing, or values the loop refuses (the message names them).
        DesignError
            The heading hold cannot be designed with these settings on the controller's model.
        """
        settings = LoopSettings.from_parameters(parameters)
        p = parameters
        hold = HeadingHoldSettings(
            lever_m=_parameter(p, "heading_hold_lever_m"),
            natural_frequency_rad_s=_parameter(p, "heading_hold_natural_frequency_rad_s"),
            damping_ratio=_parameter(p, "heading_hold_damping_ratio"),
            rudder_angle_max_rad=math.radians(_parameter(p, "heading_hold_rudder_angle_max_deg")),
            rudder_time_constant_s=_parameter(p, "heading_hold_rudder_time_constant_s"))
        return cls(design, actuator_timeout_s=_parameter(p, "actuator_timeout_s"), heading_hold=hold,
                   **{f.name: getattr(settings, f.name) for f in dataclasses.fields(settings)})

    def configure(self, settings: LoopSettings) -> None:
        """Put live settings in force from the next step; the estimate, the counters and the gate's history stay."""
        self.cross_track_limit_m = settings.cross_track_limit_m
        self.turn_rudder_angle_rad = settings.turn_rudder_angle_rad
        self.stale_after_ns = round(settings.stale_after_s * 1e9)
        self.max_gap_periods = settings.max_gap_periods
        self.policy, self.gate = settings.failsafe, settings.innovation_gate
        self.trim_alpha = min(1.0, self.dt_s / settings.rudder_trim_time_constant_s)
        if not settings.governor.enabled:
            self.governor = None
        elif self.governor is None or self.governor.settings != settings.governor:
            self.governor = ReferenceGovernor(self.design, settings.governor)  # r restarts from the next measurement

    def reset(self, reason: str) -> None:
        """Forget the estimate (a new line, the end of a turn, a long gap); counted once per estimate forgotten.

        A rudder-trim estimate (a disturbance state of the design) is kept: the trim belongs to the boat, not
        to the line; a cross-track drift belongs to the line and is forgotten with it.
        """
        self.controller.reset(keep=self.kept_disturbances)
        if self.governor is not None:
            self.governor.reset()
        if self.active or not self.started:  # not again for an estimate a gap or a turn has already forgotten
            self.counters.resets += 1
            self.last_reset_reason = reason
        self.active = False
        self.unmeasured_periods = 0
        self.gate_ready_steps = 0
        self.gated_in_row = 0
        self.on_dead_reckoning = False

    def sent_hold(self) -> None:
        """A hold went out that did not come from :meth:`step` (a watchdog): what the estimator must assume."""
        self.last_sent_rad_s = 0.0

    def deadline(self, now_ns: int, *, since_ns: int | None = None) -> ControlDecision:
        """No track error came for the node's deadline: the safe command (rudder centred, wing feathered).

        `since_ns` is when the last track error arrived (for the reason).
        """
        waited = "" if since_ns is None else f" for {(now_ns - since_ns) / 1e9:.2f} s"
        return self.safe_command(now_ns, f"no track error{waited}: rudder centred, wing feathered")

    def safe_command(self, now_ns: int, reason: str) -> ControlDecision:
        """The safe command outside a step (a deadline, a shutdown), stamped `now_ns`, failsafe CENTRE_RUDDER.

        The rudder then moves at the bridge's centring rate, which the estimator cannot predict: it is reset.
        """
        return self._safe(now_ns, Failsafe.CENTRE_RUDDER, reason, 0)

    def _in_force(self, period: int) -> float:
        """The command in force `period` periods after the last one sent (the actuator times out)."""
        return self.last_sent_rad_s if period * self.dt_s <= self.actuator_timeout_s + 1e-9 else 0.0

    def _coast(self, periods: int, *, first: int = 1) -> int:
        """Predict the estimate through `periods` periods without a measurement; reset past the limit."""
        if not self.active or periods <= 0:
            return 0
        self.unmeasured_periods += periods
        if self.unmeasured_periods > self.max_gap_periods:
            self.reset(f"no measurement for {self.unmeasured_periods} periods")
            return 0
        for j in range(first, first + periods):
            self.controller.predict(self._in_force(j))
        self.counters.predicted_periods += periods
        return periods

    def step(self, e: ControlInput, now_ns: int) -> ControlDecision | None:
        """One track error; None when its stamp is a duplicate or out of order (refused, counted)."""
        missing = 0
        if self.last_stamp_ns is not None:
            if e.stamp_ns == self.last_stamp_ns:
                self.counters.duplicates += 1
                return None
            if e.stamp_ns < self.last_stamp_ns:
                self.counters.out_of_order += 1
                return None
            missing = max(0, round((e.stamp_ns - self.last_stamp_ns) / self.dt_ns) - 1)
        self.last_stamp_ns = e.stamp_ns
        self.counters.steps += 1
        if missing:
            self.counters.gaps += 1
        predicted = self._coast(missing)

        if e.phase is Phase.DONE:
            self.unusable_periods = 0
            return self._safe(e.stamp_ns, Failsafe.MISSION_END, "mission done or none given: rudder centred, wing feathered",
                              predicted)
        reason = self._hold_reason(e, now_ns)
        if reason is not None:
            self.unusable_periods += missing + 1
            if self.unusable_periods > self.max_gap_periods:
                return self._safe(e.stamp_ns, Failsafe.CENTRE_RUDDER,
                                  f"{reason} ({self.unusable_periods} periods without a usable track error): "
                                  f"rudder centred, wing feathered", predicted)
            return self._hold(e, reason, predicted)
        self.unusable_periods = 0
        failsafe, failsafe_reason = Failsafe.NONE, ""
        dead_reckoned = int(e.position_source) == PositionSource.DEAD_RECKONING
        if dead_reckoned:
            failsafe = self.policy.fix_lost_stage(e.fix_lost_s)
            failsafe_reason = self.policy.stage_reason(failsafe, e.fix_lost_s)
            if failsafe is Failsafe.CENTRE_RUDDER:
                return self._safe(e.stamp_ns, failsafe, failsafe_reason, predicted)
            if failsafe is Failsafe.HEADING_HOLD:
                return self._heading_hold(e, failsafe_reason, predicted)
            self.counters.dead_reckoning_steps += 1
        if e.phase is Phase.TURNING:
            rate = turn_rate_command(rudder_angle_rad=e.rudder_angle_rad, target_rad=e.turn_direction * self.turn_rudder_angle_rad,
                                     dt_s=self.dt_s, limit_rad_s=self.limit)
            if self.active:
                self.reset("turn")
            self.line_id, self.phase = e.line_id, e.phase
            self.counters.turns += 1
            self.last_sent_rad_s = rate
            return ControlDecision(e.stamp_ns, rate, CommandKind.OPEN_LOOP, LoopStatus.ACTIVE, "open-loop turn",
                                   saturated=abs(rate) >= self.limit, predicted_periods=predicted,
                                   failsafe=failsafe, failsafe_reason=failsafe_reason)
        status, message = LoopStatus.ACTIVE, ""
        if not self.active or e.line_id != self.line_id or self.phase is not Phase.TRACKING:
            self.reset(f"line {e.line_id}")
            status, message = LoopStatus.RESET, f"estimator reset for line {e.line_id}"
            self.active = self.started = True
        self.line_id, self.phase = e.line_id, e.phase
        # ControlInput is frozen; the protocol only reads the fields
        if self.governor is not None:  # the true measurement, in the coordinates of the governor's reference
            measured = measurement(cast(TrackErrorValues, e), normalized=self.normalized)
            y = self.governor.shift(self.controller, measured, e.normalization_speed_mps or e.speed_mps)
            clipped = False
        else:
            y = measured = measurement(cast(TrackErrorValues, e), normalized=self.normalized,
                                       cross_track_limit_m=self.cross_track_limit_m)
            clipped = abs(e.cross_track_m) > self.cross_track_limit_m
        check = self._gate_check(e, y, clipped)
        if check is not None and check.refused:
            if not dead_reckoned and self.on_dead_reckoning:
                self.reset("fix back after dead reckoning")
                self.counters.gate_resets += 1
                status, message = LoopStatus.RESET, (f"fix back: {check.describe(self.gate)}; estimator reset onto the fix")
                self.active = True
            elif self.gate_ready_steps >= self.gate.max_consecutive:
                self.gated_in_row += 1
                self.counters.gated += 1
                if self.gated_in_row <= self.gate.max_consecutive:
                    return self._gated(e, y, measured, check, predicted, failsafe, failsafe_reason)
                self.reset("innovation gated")
                self.counters.gate_resets += 1
                status, message = LoopStatus.RESET, (f"{check.describe(self.gate)}: {self.gate.max_consecutive} steps in a "
                                                     f"row, taken as a real change; estimator reset")
                self.active = True
        # far off the line (the cross-track clipped for an intercept) the disturbance estimates must not wind up
        result = self.controller.step(y, hold=clipped)
        if not math.isfinite(result.rudder_rate_rad_s) or not np.all(np.isfinite(result.x_hat_next)):
            self.reset("non-finite estimate")
            return self._hold(e, "controller produced a non-finite command; estimator reset", predicted)
        self.unmeasured_periods = 0
        self.gated_in_row = 0
        self.gate_ready_steps = self.gate_ready_steps + 1 if (check is not None and not clipped and not check.refused) else 0
        self.on_dead_reckoning = dead_reckoned
        if not dead_reckoned and math.isfinite(e.rudder_angle_rad):
            trim = e.rudder_angle_rad if self.rudder_trim_rad is None else self.rudder_trim_rad
            self.rudder_trim_rad = trim + self.trim_alpha * (e.rudder_angle_rad - trim)
        self.last_sent_rad_s = result.rudder_rate_rad_s
        return ControlDecision(e.stamp_ns, result.rudder_rate_rad_s, CommandKind.CONTROL, status, message,
                               saturated=result.saturated, y=measured, x_hat=self._true_estimate(result.x_hat_next),
                               innovation=result.innovation,
                               predicted_periods=predicted, failsafe=failsafe, failsafe_reason=failsafe_reason,
                               disturbances_frozen=result.disturbances_frozen,
                               reference=self.governor.reference or 0.0 if self.governor is not None else 0.0)

    def _gate_check(self, e: ControlInput, y: FloatArray, clipped: bool) -> GateResult | None:
        """The innovation this measurement would have, against the gate (None: no estimator, or no gate)."""
        if self.design.kind is not ControllerKind.LQG or not self.gate.enabled or not self.started:
            return None
        trial = lqg_step(self.design, self.controller.x_hat, y, hold=clipped)
        return self.gate.check(trial.innovation, normalization=Normalization(self.design.model.normalization),
                               speed_mps=e.normalization_speed_mps)

    def _true_estimate(self, x_hat: FloatArray) -> FloatArray:
        """The estimate in the line's coordinates (the governor's estimate is of the state less v r)."""
        if self.governor is None or not self.governor.reference or self.design.kind is not ControllerKind.LQG:
            return x_hat
        return x_hat + self.governor.v * self.governor.reference

    def _gated(self, e: ControlInput, y: FloatArray, measured: FloatArray, check: GateResult, predicted: int,
               failsafe: Failsafe, failsafe_reason: str) -> ControlDecision:
        """The refused outputs replaced by their prediction (innovation 0 there); the others update as usual.

        A position outlier moves the cross-track alone: the azimuth (from the GPS velocity or the heading) and
        the rudder angle still correct the estimate, which a skipped update would lose (with the identified
        observer gain one skipped update moves the rudder by about as much as the outlier's next steps would).
        """
        trial = lqg_step(self.design, self.controller.x_hat, y, hold=True)
        y_used = y.copy()
        if check.cross_track_refused:
            y_used[0] -= trial.innovation[0]
        if check.azimuth_refused:
            y_used[1] -= trial.innovation[1]
        result = self.controller.step(y_used, hold=True)
        self.last_sent_rad_s = result.rudder_rate_rad_s
        message = f"{check.describe(self.gate)}: predicted ({self.gated_in_row} in a row, {self.counters.gated} in all)"
        return ControlDecision(e.stamp_ns, result.rudder_rate_rad_s, CommandKind.CONTROL, LoopStatus.ACTIVE, message,
                               saturated=result.saturated, y=measured, x_hat=self._true_estimate(result.x_hat_next),
                               innovation=trial.innovation,
                               predicted_periods=predicted, failsafe=failsafe, failsafe_reason=failsafe_reason, gated=True,
                               disturbances_frozen=result.disturbances_frozen)

    def _heading_hold(self, e: ControlInput, reason: str, predicted: int) -> ControlDecision:
        """The line's course on the heading sensor; the estimator is reset (no cross-track to run on)."""
        if self.active:
            self.reset("heading hold")
        self.line_id, self.phase = e.line_id, e.phase
        rate, saturated = self.heading_hold.rudder_rate(
            azimuth_error_rad=e.azimuth_error_rad, yaw_rate_rad_s=e.yaw_rate_rad_s, rudder_angle_rad=e.rudder_angle_rad,
            speed_mps=e.speed_mps, rudder_trim_rad=self.rudder_trim_rad or 0.0)
        self.counters.heading_hold_steps += 1
        self.last_sent_rad_s = rate
        return ControlDecision(e.stamp_ns, rate, CommandKind.CONTROL, LoopStatus.ACTIVE, "heading hold",
                               saturated=saturated, predicted_periods=predicted, failsafe=Failsafe.HEADING_HOLD,
                               failsafe_reason=reason)

    def _hold_reason(self, e: ControlInput, now_ns: int) -> str | None:
        if not e.valid:
            return f"track error invalid: {e.invalid_reason or 'no fix, stale or non-finite sensors'}"
        values = (e.cross_track_m, e.azimuth_error_rad, e.rudder_angle_rad, e.cross_track_normalized, e.azimuth_error_normalized)
        if not all(math.isfinite(v) for v in values):
            return "track error has non-finite values"
        if int(e.position_source) == PositionSource.DEAD_RECKONING and not all(
                math.isfinite(v) for v in (e.fix_lost_s, e.yaw_rate_rad_s, e.speed_mps)):
            return "dead-reckoned track error has non-finite fix_lost_s, yaw rate or speed"
        if int(e.position_source) not in {int(s) for s in PositionSource}:
            return f"track error has unknown position source {e.position_source}"
        if now_ns - e.stamp_ns > self.stale_after_ns:
            return f"track error stale by {(now_ns - e.stamp_ns) / 1e9:.2f} s"
        if e.phase is Phase.TRACKING and e.normalization != int(self.design.model.normalization):
            return (f"track error normalization {e.normalization}, the controller's model expects "
                    f"{int(self.design.model.normalization)}")
        return None

    def _hold(self, e: ControlInput, reason: str, predicted: int) -> ControlDecision:
        self.last_sent_rad_s = 0.0
        predicted += self._coast(1, first=0)  # this period runs on the hold just sent
        self.counters.holds += 1
        key = reason.split(":")[0]
        self.counters.hold_reasons[key] = self.counters.hold_reasons.get(key, 0) + 1
        return ControlDecision(e.stamp_ns, 0.0, CommandKind.HOLD, LoopStatus.HOLD, reason, predicted_periods=predicted)

    def _safe(self, stamp_ns: int, failsafe: Failsafe, reason: str, predicted: int) -> ControlDecision:
        """The safe command: the bridge centres the rudder at its own bounded rate; the estimator cannot follow it."""
        if self.active:
            self.reset(f"safe command: {failsafe.name.lower()}")
        self.last_sent_rad_s = 0.0
        self.counters.safe += 1
        key = reason.split(":")[0]
        self.counters.hold_reasons[key] = self.counters.hold_reasons.get(key, 0) + 1
        return ControlDecision(stamp_ns, 0.0, CommandKind.SAFE, LoopStatus.HOLD, reason, predicted_periods=predicted,
                               failsafe=failsafe, failsafe_reason=reason)
