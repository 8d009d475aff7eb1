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
- with disturbance states (core.disturbance), their estimates freeze while
  the cross-track is clipped for an intercept and while the command
  saturates (inside LqgController.step), and stay as they are through a
  prediction: no wind-up through holds, turns or gaps.

:class:`ControlLoop` is what the lqg_controller node adapts; it is tested
here without rclpy.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from .disturbance import Disturbance
from .guidance import Phase
from .lqg import ControllerDesign, LqgController, TrackErrorValues, measurement
from .shapes import FloatArray
from .turns import turn_rate_command

__all__ = ["CommandKind", "LoopStatus", "ControlInput", "ControlDecision", "LoopCounters", "ControlLoop"]


class CommandKind(enum.IntEnum):
    """Values match atlantis_msgs/RudderCommand.mode."""

    CONTROL = 0
    HOLD = 1
    OPEN_LOOP = 2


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
    hold_reasons: dict[str, int] = field(default_factory=dict)


class ControlLoop:
    """Track errors in, one :class:`ControlDecision` each (None for a refused stamp)."""

    def __init__(self, design: ControllerDesign, *, cross_track_limit_m: float = 5.0,
                 turn_rudder_angle_rad: float = math.radians(15.0), stale_after_s: float = 0.5,
                 max_gap_periods: int = 3, actuator_timeout_s: float = 0.5) -> None:
        if max_gap_periods < 0:
            raise ValueError(f"max_gap_periods must be >= 0; found {max_gap_periods}")
        for name, value in (("cross_track_limit_m", cross_track_limit_m), ("stale_after_s", stale_after_s),
                            ("actuator_timeout_s", actuator_timeout_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive; found {value!r}")
        self.design = design
        self.controller = LqgController(design)
        names = design.augmentation.names if design.augmentation is not None else ()
        self.kept_disturbances = tuple(n for n in names if n == Disturbance.RUDDER_TRIM.value)
        self.dt_s = design.model.dt_s
        self.dt_ns = round(self.dt_s * 1e9)
        self.limit = design.rudder_rate_limit_rad_s
        self.cross_track_limit_m = cross_track_limit_m
        self.turn_rudder_angle_rad = turn_rudder_angle_rad
        self.stale_after_ns = round(stale_after_s * 1e9)
        self.max_gap_periods = max_gap_periods
        self.actuator_timeout_s = actuator_timeout_s
        self.normalized = int(design.model.normalization) != 0
        self.counters = LoopCounters()
        self.last_stamp_ns: int | None = None
        self.last_sent_rad_s = 0.0
        self.active = False  # the estimator runs on the current line
        self.unmeasured_periods = 0
        self.line_id = -1
        self.phase = Phase.DONE
        self.last_reset_reason = ""
        self.started = False  # the estimator has run at least once

    def reset(self, reason: str) -> None:
        """Forget the estimate (a new line, the end of a turn, a long gap); counted once per estimate forgotten.

        A rudder-trim estimate (a disturbance state of the design) is kept: the trim belongs to the boat, not
        to the line; a cross-track drift belongs to the line and is forgotten with it.
        """
        self.controller.reset(keep=self.kept_disturbances)
        if self.active or not self.started:  # not again for an estimate a gap or a turn has already forgotten
            self.counters.resets += 1
            self.last_reset_reason = reason
        self.active = False
        self.unmeasured_periods = 0

    def sent_hold(self) -> None:
        """A hold went out that did not come from :meth:`step` (a watchdog): what the estimator must assume."""
        self.last_sent_rad_s = 0.0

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

        reason = self._hold_reason(e, now_ns)
        if reason is not None:
            return self._hold(e, reason, predicted)
        if e.phase is Phase.TURNING:
            rate = turn_rate_command(rudder_angle_rad=e.rudder_angle_rad, target_rad=e.turn_direction * self.turn_rudder_angle_rad,
                                     dt_s=self.dt_s, limit_rad_s=self.limit)
            if self.active:
                self.reset("turn")
            self.line_id, self.phase = e.line_id, e.phase
            self.counters.turns += 1
            self.last_sent_rad_s = rate
            return ControlDecision(e.stamp_ns, rate, CommandKind.OPEN_LOOP, LoopStatus.ACTIVE, "open-loop turn",
                                   saturated=abs(rate) >= self.limit, predicted_periods=predicted)
        status, message = LoopStatus.ACTIVE, ""
        if not self.active or e.line_id != self.line_id or self.phase is not Phase.TRACKING:
            self.reset(f"line {e.line_id}")
            status, message = LoopStatus.RESET, f"estimator reset for line {e.line_id}"
            self.active = self.started = True
        self.line_id, self.phase = e.line_id, e.phase
        # ControlInput is frozen; the protocol only reads the fields
        y = measurement(cast(TrackErrorValues, e), normalized=self.normalized, cross_track_limit_m=self.cross_track_limit_m)
        # far off the line (the cross-track clipped for an intercept) the disturbance estimates must not wind up
        result = self.controller.step(y, hold=abs(e.cross_track_m) > self.cross_track_limit_m)
        if not math.isfinite(result.rudder_rate_rad_s) or not np.all(np.isfinite(result.x_hat_next)):
            self.reset("non-finite estimate")
            return self._hold(e, "controller produced a non-finite command; estimator reset", predicted)
        self.unmeasured_periods = 0
        self.last_sent_rad_s = result.rudder_rate_rad_s
        return ControlDecision(e.stamp_ns, result.rudder_rate_rad_s, CommandKind.CONTROL, status, message,
                               saturated=result.saturated, y=y, x_hat=result.x_hat_next, innovation=result.innovation,
                               predicted_periods=predicted)

    def _hold_reason(self, e: ControlInput, now_ns: int) -> str | None:
        if e.phase is Phase.DONE:
            return "mission done or none given"
        if not e.valid:
            return f"track error invalid: {e.invalid_reason or 'no fix, stale or non-finite sensors'}"
        values = (e.cross_track_m, e.azimuth_error_rad, e.rudder_angle_rad, e.cross_track_normalized, e.azimuth_error_normalized)
        if not all(math.isfinite(v) for v in values):
            return "track error has non-finite values"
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
