"""The lockstep protocol between the simulated plant and the GNC: which step waits, for what, and for how long.

Contract (stated once; atlantis_sim.core.bus_plant drives it, plant_sim only converts):

- **A step.** Each fix that paces a GNC step (atlantis_gnc.core.navigation.pacing,
  the rule line_guidance applies), and each deadline step the GNC takes without a
  fix in a GPS-silent window, is *awaited*: an :class:`AwaitedStep` with the sim
  time its command answers (`answer_s`: the fix time, or the missed epoch + the
  deadline) and the stamp its command carries (`stamp_ms`: the fix's, or the
  missed epoch's, in ms: atlantis_can_bridge.core.rudder_frame.stamp_ms).
- **What a step waits for.** The plant integrates freely until sim time reaches
  ``answer_s + command_latency_s`` of the oldest awaited step (:meth:`Lockstep.blocking_step`);
  there it stops until a RudderCommand frame whose `stamp_ms` equals the step's
  has reached the actuator. That command acts at exactly that sim time, so the
  run is the same whatever the machine's load.
- **Matching by stamp.** A command is matched to the awaited step with its stamp,
  whichever that is (not only the oldest: a late command for an older step that
  is still awaited answers it) (:meth:`Lockstep.match`). A stamp among the last
  :data:`ANSWERED_KEPT` answered is a repeat (a resend crossed the answer):
  counted, ignored. Any other stamp is unmatched: counted, and it acts (out of
  step, at once) only when its mode is the bridge's own safe command (HOLD, SAFE).
- **Resends.** While blocked, every `resend_s` of wall time the step's frames (the
  same bytes that went out at its fix) go out again, and /clock with them
  (:meth:`Lockstep.poll` -> :attr:`WaitAction.RESEND`).
- **Giving up.** A step blocked for more than its bound of wall time
  (`start_timeout_s` for the fix at 0 s, when the graph may still be matching,
  `timeout_s` after) is given up: dropped, counted in `timeouts`, and the plant
  goes on without its command (:attr:`WaitAction.GIVE_UP`).

Wall time is the caller's clock (monotonic seconds, passed in); sim time is the
plant's. Nothing here reads a clock or sends anything.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass

__all__ = ["ANSWERED_KEPT", "AwaitedStep", "CommandMatch", "Lockstep", "LockstepStats", "StepFrames", "WaitAction"]

ANSWERED_KEPT = 16
"""How many answered stamps are remembered to tell a repeated answer from an unmatched command."""
_EPS_S = 1e-9

StepFrames = tuple[tuple[int, bytes], ...]
"""(frame id, data) of the frames a step's fix went out with, in the order they were sent."""


@dataclass(frozen=True)
class AwaitedStep:
    """A GNC step the plant waits for: its command (stamped `stamp_ms`) acts at `answer_s` + command latency."""

    answer_s: float
    stamp_ms: int


class CommandMatch(enum.Enum):
    """What a command's stamp is to the lockstep."""

    ANSWERS = "answers"
    """It answers an awaited step (now taken off the awaited ones)."""
    REPEAT = "repeat"
    """It answers a step already answered (a resend crossed the answer): ignore it."""
    UNMATCHED = "unmatched"
    """It answers no step awaited or recently answered (late for a step given up on, or a safe command)."""


class WaitAction(enum.Enum):
    """What the blocked plant does on one poll of its wait."""

    WAIT = "wait"
    RESEND = "resend"
    """Send the step's frames (and /clock) again, then keep waiting."""
    GIVE_UP = "give_up"
    """The step was dropped: go on without its command."""


@dataclass
class LockstepStats:
    """What the lockstep did: GNC steps waited for, wall time spent waiting, commands given up on."""

    gnc_steps: int = 0
    timeouts: int = 0
    resends: int = 0
    repeats: int = 0
    unmatched_commands: int = 0
    wait_total_s: float = 0.0
    wait_max_s: float = 0.0


class Lockstep:
    """The awaited steps, their frames for a resend, the answered stamps and the wait's wall-clock bookkeeping.

    Parameters
    ----------
    command_latency_s
        A step's command acts this long after its `answer_s`, s (sim).
    resend_s
        Wall time between resends of a blocked step's frames, s.
    timeout_s
        Wall time a step may block before it is given up, s.
    start_timeout_s
        The same bound for the step of the fix at 0 s (the graph may still be matching), s.
    """

    def __init__(self, *, command_latency_s: float, resend_s: float, timeout_s: float, start_timeout_s: float) -> None:
        self.command_latency_s = command_latency_s
        self.resend_s = resend_s
        self.timeout_s = timeout_s
        self.start_timeout_s = start_timeout_s
        self.stats = LockstepStats()
        self.awaiting: deque[AwaitedStep] = deque()
        """Steps not yet answered, oldest first."""
        self.step_frames: dict[int, StepFrames] = {}
        """stamp_ms -> the frames its fix went out with (for a resend)."""
        self.answered: deque[int] = deque(maxlen=ANSWERED_KEPT)
        """stamp_ms of the last steps whose command came."""
        self.blocked_since_s: float | None = None
        """Wall time the current wait began; None when not blocked."""
        self.last_resend_s = 0.0

    def await_step(self, answer_s: float, stamp_ms: int) -> AwaitedStep:
        """A new GNC step to wait for (counted)."""
        step = AwaitedStep(answer_s, stamp_ms)
        self.awaiting.append(step)
        self.stats.gnc_steps += 1
        return step

    def keep_frames(self, time_s: float, frames: StepFrames) -> None:
        """The frames sent at sim time `time_s`: kept for a resend when the newest awaited step's fix is at `time_s`."""
        if self.awaiting and self.awaiting[-1].answer_s == time_s:
            self.step_frames[self.awaiting[-1].stamp_ms] = frames

    def blocking_step(self, time_s: float) -> AwaitedStep | None:
        """The oldest awaited step whose command must act before the next integration step from sim time `time_s`."""
        if self.awaiting and self.awaiting[0].answer_s + self.command_latency_s <= time_s + _EPS_S:
            return self.awaiting[0]
        return None

    def match(self, stamp_ms: int, now_s: float) -> tuple[CommandMatch, AwaitedStep | None]:
        """A command stamped `stamp_ms` came at wall time `now_s`: the step it answers (taken off, the wait ended), or
        why it answers none (counted)."""
        answered = next((step for step in self.awaiting if step.stamp_ms == stamp_ms), None)
        if answered is not None:
            self.awaiting.remove(answered)
            self.step_frames.pop(answered.stamp_ms, None)
            self.answered.append(answered.stamp_ms)
            self.end_wait(now_s)
            return CommandMatch.ANSWERS, answered
        if stamp_ms in self.answered:
            self.stats.repeats += 1
            return CommandMatch.REPEAT, None
        self.stats.unmatched_commands += 1
        return CommandMatch.UNMATCHED, None

    def begin_wait(self, now_s: float) -> bool:
        """The plant blocks at wall time `now_s`; True when this starts a new wait (then /clock goes out)."""
        if self.blocked_since_s is not None:
            return False
        self.blocked_since_s = self.last_resend_s = now_s
        return True

    def limit_s(self, step: AwaitedStep) -> float:
        """The wall time `step` may block: `start_timeout_s` for the fix at 0 s, `timeout_s` after."""
        return self.start_timeout_s if step.answer_s == 0.0 else self.timeout_s

    def poll(self, step: AwaitedStep, now_s: float) -> tuple[WaitAction, ...]:
        """One look at the blocked `step` at wall time `now_s`: resend when `resend_s` passed since the last (or the
        wait's start), give up when blocked longer than its limit (both can happen on one poll, in that order).

        `step` must be the blocking step and :meth:`begin_wait` called.
        """
        if self.blocked_since_s is None:
            raise RuntimeError("Lockstep.poll needs a wait begun (begin_wait)")
        actions: list[WaitAction] = []
        if now_s - self.last_resend_s >= self.resend_s:
            self.last_resend_s = now_s
            self.stats.resends += 1
            actions.append(WaitAction.RESEND)
        if now_s - self.blocked_since_s > self.limit_s(step):
            actions.append(WaitAction.GIVE_UP)
        return tuple(actions) or (WaitAction.WAIT,)

    def give_up(self, step: AwaitedStep, now_s: float) -> None:
        """Drop `step` (counted): the plant goes on without its command."""
        self.awaiting.remove(step)
        self.step_frames.pop(step.stamp_ms, None)
        self.stats.timeouts += 1
        self.end_wait(now_s)

    def frames_of(self, step: AwaitedStep) -> StepFrames:
        """The frames `step`'s fix went out with (none kept: empty)."""
        return self.step_frames.get(step.stamp_ms, ())

    def end_wait(self, now_s: float) -> None:
        """A wait ended at wall time `now_s` (answered or given up): its wall time counted."""
        if self.blocked_since_s is not None:
            waited = now_s - self.blocked_since_s
            self.stats.wait_total_s += waited
            self.stats.wait_max_s = max(self.stats.wait_max_s, waited)
            self.blocked_since_s = None
