"""The bridge's command side as one step object: commands and timer events in, frames, timer moves and lines out.

:class:`BridgeStep` takes, each with a reading of the clocks
(:class:`.bridge_clock.BridgeTime`, judged by its :class:`.bridge_clock.StampPolicy`):

- a rudder command (:meth:`BridgeStep.rudder_command`): before the clock has
  started it is refused (`clock_not_started`); else checked by the gate
  (:class:`.command_gate.RudderCommandGate`; a MODE_SAFE at the centring rate
  of the angle measured at its stamp, :mod:`.centring`). A valid one re-arms
  the command deadline (`command_timeout_s`) and the feather deadline, ends a
  command loss (the safe cycle stops, a wing feathered for it gets its
  commanded mode back at once), and goes out as a RudderCommand frame with
  its own stamp, just after the wing's frame when the wing's cycle or a
  commanded change is due with it (:mod:`.wing_cycle`);
- the command deadline (:meth:`BridgeStep.command_deadline`): fired early by
  more than :data:`DEADLINE_TOLERANCE_S` (the node's clock on sim time may lag
  the bus time by a /clock period) it re-arms for the rest; else a command
  loss begins: a MODE_SAFE frame at the centring rate of the latest measured
  angle, stamped with the bridge's own stamp, then one per command cycle
  (:meth:`BridgeStep.safe_cycle`), and the wing's frame at once, its cycle
  on the timer from then on;
- the feather deadline (:meth:`BridgeStep.feather_deadline`),
  `command_loss_feather_s` after the last valid command: the wing is
  feathered (sent at once when that changes its mode); armed before sim time
  started (clock 0) it counts again from the first reading;
- a wing command (:meth:`BridgeStep.wing_command`), checked by
  :class:`.wing_gate.WingCommandGate`: a change waits for the next rudder
  command while valid ones flow, else goes at once;
- the wing's timer (:meth:`BridgeStep.wing_cycle_timer`): the cycle frame, only
  while no valid rudder commands flow; the heartbeat; the shutdown (MODE_SAFE
  and FEATHER).

Frames go out through the :class:`.transmit.Transmitter` (rolling counters,
counts, CRC), in the order above; the deadlines and cycles are moved through
`timers` (:class:`TimerPort`: the node's ROS timers); lines to log go to
`report(level, line)`. Refused commands are counted by their gate and
returned as :attr:`Outcome.REFUSED` (the node says them, throttled). Times in
the gates are seconds on the bridge's clock, stamps ns. The step runs on the
executor thread; only :attr:`BridgeStep.rudder_angles` is fed from the
receive thread.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from typing import Any, Protocol

from .accounting import HEARTBEAT_PREFIX, SELF_MODULE
from .bridge_clock import BridgeTime, StampPolicy
from .centring import AngleHistory, CentringLaw, CentringRate
from .command_gate import CommandMode, GateDecision, RudderCommandGate
from .dbc import CanCodec
from .diagnostics import StatusReport, rudder_report, wing_report
from .rudder_frame import RUDDER_COMMAND, rudder_command_frame
from .session import ReportLevel
from .transmit import Transmitter
from .wing_cycle import WingChange, WingCycle
from .wing_frame import WING_COMMAND, WingMode, wing_command_frame
from .wing_gate import WingCommandGate

__all__ = ["BridgeStep", "BridgeTimer", "TimerPort", "Outcome", "DEADLINE_TOLERANCE_S", "centring_law"]

DEADLINE_TOLERANCE_S = 1e-3
"""A deadline timer that fires within this of its deadline has reached it (timers tick on whole ns), s."""


class BridgeTimer(enum.Enum):
    """The node's timers the step moves."""

    COMMAND_DEADLINE = "command_deadline"
    FEATHER_DEADLINE = "feather_deadline"
    SAFE_CYCLE = "safe_cycle"
    WING_CYCLE = "wing_cycle"


class TimerPort(Protocol):
    """The node's timers, as the step moves them."""

    def reset(self, timer: BridgeTimer, period_ns: int | None = None) -> None:
        """Start `timer` again from now (with period `period_ns`, set first, when given)."""

    def cancel(self, timer: BridgeTimer, period_ns: int | None = None) -> None:
        """Stop `timer` (then give it period `period_ns`, for when it is reset, when given)."""


class Outcome(enum.Enum):
    """What became of a command."""

    TAKEN = "taken"
    REFUSED = "refused"  # by its gate (counted there)
    BEFORE_CLOCK = "before_clock"  # the clock has not started (counted as clock_not_started)


def centring_law(p: Mapping[str, Any], command_cycle_s: float) -> CentringLaw:
    """The centring law parameters `p` ask for (centre_*); ValueError naming the bad one.

    Its time constant must be at least the command cycle, or a safe frame held for a cycle overshoots centre."""
    if p["centre_time_constant_s"] < command_cycle_s:
        raise ValueError(f"parameter centre_time_constant_s must be at least the command cycle "
                         f"({command_cycle_s:g} s) or the rudder overshoots centre; found {p['centre_time_constant_s']}")
    return CentringLaw(p["centre_time_constant_s"], p["centre_rate_max_rad_s"], p["centre_deadband_rad"],
                       p["centre_angle_max_age_s"])


def _ns(period_s: float) -> int:
    return round(period_s * 1e9)


class BridgeStep:
    """The command side of the bridge (module docstring). `centring` may be replaced (live parameters)."""

    def __init__(self, *, codec: CanCodec, policy: StampPolicy, command_timeout_s: float, command_max_age_s: float,
                 centring: CentringLaw, transmitter: Transmitter, timers: TimerPort,
                 report: Callable[[ReportLevel, str], None]) -> None:
        self.codec, self.policy, self.centring = codec, policy, centring
        self.transmitter, self.timers, self.report = transmitter, timers, report
        low, high = codec.signal_range(RUDDER_COMMAND, "rudder_rate_rad_s")
        self.gate = RudderCommandGate(min(-low, high), command_timeout_s, command_max_age_s)
        self.wing_gate = WingCommandGate(command_max_age_s)
        self.wing_cycle = WingCycle(codec.cycle_time_s(WING_COMMAND))
        self.wing_change = WingChange()
        self.wing_sent_mode: WingMode | None = None
        self.rudder_angles = AngleHistory()  # (stamp s on the bridge's clock, angle rad) of the latest frames
        self.command_loss = False  # the bridge sends MODE_SAFE on its own
        self.command_loss_since_s = -math.inf
        self.feather_armed_ns = 0  # the node's clock when the feather deadline was last armed (0: before sim time)
        self.rejected_reported = 0

    def arm(self, at: BridgeTime) -> None:
        """The node's timers were created at `at`: the feather deadline counts from then."""
        self.feather_armed_ns = at.clock_ns

    @property
    def commands_flow(self) -> bool:
        """Valid rudder commands have come and the deadline has not fired since."""
        return math.isfinite(self.gate.last_valid_s) and not self.command_loss

    def centring_rate(self, now_s: float, at_stamp_s: float | None = None) -> CentringRate:
        """The centring rate from the angle measured at `at_stamp_s` (a GNC command's stamp: core.centring), else
        the latest; its age is judged at `now_s` either way."""
        sample = self.rudder_angles.latest() if at_stamp_s is None else self.rudder_angles.at(at_stamp_s)
        if sample is None:
            return self.centring.rate(None, math.inf)
        stamp_s, angle_rad = sample
        return self.centring.rate(angle_rad, now_s - stamp_s)

    # --- rudder ------------------------------------------------------------

    def rudder_command(self, rudder_rate_rad_s: float, mode: int, stamp_ns: int, at: BridgeTime) -> Outcome:
        """A RudderCommand as received (module docstring)."""
        if not self.policy.started(at):
            self.gate.rejected["clock_not_started"] += 1
            return Outcome.BEFORE_CLOCK
        now_s = self.policy.now_s(at)
        centring = self.centring_rate(now_s, stamp_ns / 1e9) if mode == CommandMode.SAFE else None
        last = self.gate.last
        was_safe = last is not None and last.mode is CommandMode.SAFE and not last.own
        decision = self.gate.command(rudder_rate_rad_s, mode, stamp_ns / 1e9, now_s, centring)
        if decision is None:
            return Outcome.REFUSED
        self.timers.reset(BridgeTimer.COMMAND_DEADLINE, _ns(self.gate.timeout_s))
        self.timers.reset(BridgeTimer.FEATHER_DEADLINE)
        self.feather_armed_ns = at.clock_ns
        if self.command_loss:
            self.command_loss = False
            self.timers.cancel(BridgeTimer.SAFE_CYCLE)
            self.report("info", f"failsafe cleared: valid commands again after {now_s - self.command_loss_since_s:.2f} s")
            if self.wing_gate.loss_feathered:
                self.wing_gate.command_back()
                self._send_wing_if_changed()
        if decision.mode is CommandMode.SAFE and not was_safe:
            self.report("info", f"SAFE commanded by the GNC: {decision.reason}")
        change_due = self.wing_change.due_with_command(stamp_ns)
        if self.wing_cycle.due_with_command(stamp_ns) or change_due:
            self._send_wing()  # a change or the cycle, paced by the stamps (core.wing_cycle): before the command it goes with
        self._send_rudder(decision, stamp_ns)  # a received command keeps its own stamp: lockstep pairs it with its fix
        return Outcome.TAKEN

    def command_deadline(self, at: BridgeTime) -> None:
        """`command_timeout_s` after the last valid command (or the start): the bridge takes over."""
        if not self.policy.started(at):
            return  # re-fires a period later; before the clock runs there is no time to stamp a frame with
        now_s = self.policy.now_s(at)
        remaining_s = self.gate.last_valid_s + self.gate.timeout_s - now_s
        if remaining_s > DEADLINE_TOLERANCE_S:
            # The timer runs on the node's clock, which on sim time follows /clock and may lag the bus time by
            # up to a /clock period: it fired early by that lag. The deadline is the bus time's; wait out the rest.
            self.timers.reset(BridgeTimer.COMMAND_DEADLINE, _ns(remaining_s))
            return
        self.timers.cancel(BridgeTimer.COMMAND_DEADLINE, _ns(self.gate.timeout_s))
        self.command_loss, self.command_loss_since_s = True, now_s
        decision = self.gate.safe(now_s, self.centring_rate(now_s))
        self.report("warning", f"failsafe COMMAND_LOSS: MODE_SAFE from the bridge: {decision.reason}")
        self._send_rudder(decision, self.policy.own_stamp_ns(at))
        self.timers.reset(BridgeTimer.SAFE_CYCLE)
        self._send_wing()  # the commands no longer pace the wing's cycle: the timer does, from now
        self.timers.reset(BridgeTimer.WING_CYCLE)

    def safe_cycle(self, at: BridgeTime) -> None:
        """While commands are lost: a MODE_SAFE frame per command cycle at the centring rate of the latest angle."""
        if not self.command_loss:
            self.timers.cancel(BridgeTimer.SAFE_CYCLE)
            return
        now_s = self.policy.now_s(at)
        self._send_rudder(self.gate.safe(now_s, self.centring_rate(now_s)), self.policy.own_stamp_ns(at))

    def feather_deadline(self, at: BridgeTime) -> None:
        """`command_loss_feather_s` after the last valid rudder command: feather the wing."""
        if not self.policy.started(at):
            return
        if self.feather_armed_ns == 0:  # armed before sim time started: the clock's jump is no loss; count from now
            self.feather_armed_ns = at.clock_ns
            self.timers.reset(BridgeTimer.FEATHER_DEADLINE)
            return
        self.timers.cancel(BridgeTimer.FEATHER_DEADLINE)
        since = self.policy.now_s(at) - self.gate.last_valid_s
        reason = ("no valid rudder command yet" if not math.isfinite(since)
                  else f"no valid rudder command for {since:.2f} s")
        self.wing_gate.command_lost(reason)
        self.report("warning", f"failsafe COMMAND_LOSS: feathering the wing: {reason}")
        self._send_wing_if_changed()

    def _send_rudder(self, decision: GateDecision, measurement_stamp_ns: int) -> None:
        def build(counter: int) -> tuple[int, bytes]:
            return rudder_command_frame(self.codec, rudder_rate_rad_s=decision.rudder_rate_rad_s, mode=int(decision.mode),
                                        counter=counter, measurement_stamp_ns=measurement_stamp_ns)

        self.transmitter.send_counted(RUDDER_COMMAND, build)

    # --- wing --------------------------------------------------------------

    def wing_command(self, mode: int, stamp_ns: int, reason: str, at: BridgeTime) -> Outcome:
        """A WingCommand as received (module docstring)."""
        if not self.policy.started(at):
            self.wing_gate.rejected["clock_not_started"] += 1
            return Outcome.BEFORE_CLOCK
        if self.wing_gate.command(mode, stamp_ns / 1e9, self.policy.now_s(at), reason) is None:
            return Outcome.REFUSED
        if self.wing_gate.mode is self.wing_sent_mode:
            self.wing_change.sent()  # changed back before it went: nothing to send
        elif self.commands_flow:
            self.report("info", f"wing: {self.wing_gate.mode.name} ({self.wing_gate.reason}), with the next command")
            self.wing_change.commanded(stamp_ns)  # goes with the next step's rudder command (core.wing_cycle)
        else:
            self._send_wing_if_changed()  # no commands to go with
        return Outcome.TAKEN

    def wing_cycle_timer(self) -> None:
        """The wing's cycle timer: its frame, unless valid rudder commands flow (the cycle goes with them)."""
        if not self.commands_flow:
            self._send_wing()

    def _send_wing_if_changed(self) -> None:
        if self.wing_gate.mode is not self.wing_sent_mode:
            self.report("info", f"wing: {self.wing_gate.mode.name} ({self.wing_gate.reason})")
            self._send_wing()
            self.timers.reset(BridgeTimer.WING_CYCLE)  # the 1 s cycle goes on from the change

    def _send_wing(self) -> None:
        mode = self.wing_gate.mode
        if self.transmitter.send_counted(WING_COMMAND,
                                         lambda counter: wing_command_frame(self.codec, mode=int(mode), counter=counter)):
            self.wing_sent_mode = mode
            self.wing_change.sent()

    # --- the rest ------------------------------------------------------------

    def heartbeat(self) -> None:
        """This computer's heartbeat frame (status 0)."""
        name = f"{HEARTBEAT_PREFIX}{SELF_MODULE}"
        self.transmitter.send_counted(name, lambda counter: self.codec.encode(name, {"counter": counter, "status": 0}))

    def shutdown(self, at: BridgeTime) -> None:
        """The safe commands: MODE_SAFE (centring) and a feathered wing (its own contract would after 3 s)."""
        now_s = self.policy.now_s(at)
        self._send_rudder(self.gate.safe(now_s, self.centring_rate(now_s)), self.policy.own_stamp_ns(at))
        self.wing_gate.command_lost("the bridge is shutting down")
        self._send_wing()

    def failsafe(self) -> tuple[str, str]:
        """(failsafe, why): none, commanded_safe (the GNC sent MODE_SAFE) or command_loss (the bridge's own)."""
        last = self.gate.last
        if self.command_loss and last is not None:
            return "command_loss", last.reason
        if last is not None and last.mode is CommandMode.SAFE:
            return "commanded_safe", last.reason
        return "none", ""

    def rudder_report(self, now_s: float) -> StatusReport:
        """The rudder gate's diagnostics; the refusals since the last report are counted from this one."""
        g = self.gate
        failsafe, why = self.failsafe()
        report = rudder_report(failsafe=failsafe, why=why, rejected=g.rejected, rejected_reported=self.rejected_reported,
                               safe_sent=g.safe_sent, commanded_safe=g.commanded_safe, clamped=g.clamped,
                               last_valid_age_s=now_s - g.last_valid_s, tx=self.transmitter.record(RUDDER_COMMAND))
        self.rejected_reported = sum(g.rejected.values())
        return report

    def wing_report(self) -> StatusReport:
        w = self.wing_gate
        return wing_report(mode_name=w.mode.name, reason=w.reason, loss_feathered=w.loss_feathered, accepted=w.accepted,
                           rejected=w.rejected, tx=self.transmitter.record(WING_COMMAND))
