"""Health of the bus and of each module on it, for diagnostics.

Per module (a DBC node that sends frames): frames received, frame rate over a
sliding window, age of its last frame against the fastest cycle time the DBC
gives it, decode errors by kind, and its heartbeat's rolling counter; a
counter that does not advance between heartbeats marks the module frozen
(its firmware loops but its data may not be fresh). Per bus: unknown ids and
error frames, which belong to no module. Times are seconds on one clock
(the bridge's), never the wall clock of another machine.
"""

from __future__ import annotations

import enum
import math
from collections import Counter, deque
from dataclasses import dataclass, field

__all__ = ["Level", "ModuleHealth", "ModuleMonitor", "BusMonitor", "STALE_CYCLES"]

STALE_CYCLES = 3.0
"""A module is stale when its last frame is older than this many of its fastest cycle times."""


class Level(enum.IntEnum):
    """Same numbers as diagnostic_msgs/DiagnosticStatus."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True)
class ModuleHealth:
    name: str
    level: Level
    message: str
    frames: int
    rate_hz: float
    expected_rate_hz: float
    age_s: float
    errors: dict[str, int]
    heartbeat_counter: int
    heartbeat_frozen: bool


@dataclass
class ModuleMonitor:
    """One module.

    `expected_rate_hz` is the sum of 1 / cycle time over all its frames
    (heartbeats included); it is stale when its last data frame (its last
    heartbeat, for a module that sends only heartbeats) is older than
    `stale_after_s`.
    """

    name: str
    expected_rate_hz: float
    stale_after_s: float
    window_s: float = 2.0
    frames: int = 0
    errors: Counter[str] = field(default_factory=Counter)
    last_frame_s: float = -math.inf
    heartbeat_counter: int = -1
    heartbeat_repeats: int = 0
    _times: deque[float] = field(default_factory=deque)

    def frame(self, time_s: float) -> None:
        """A data frame that decoded and passed its checks."""
        self.last_frame_s = time_s
        self._count(time_s)

    def _count(self, time_s: float) -> None:
        self.frames += 1
        self._times.append(time_s)
        while self._times and self._times[0] < time_s - self.window_s:
            self._times.popleft()

    def error(self, kind: str) -> None:
        self.errors[kind] += 1

    def heartbeat(self, counter: int, time_s: float, *, data_module: bool) -> None:
        """A heartbeat frame; its counter must advance by one (mod 256)."""
        if self.heartbeat_counter >= 0:
            if counter == self.heartbeat_counter:
                self.heartbeat_repeats += 1
            else:
                if counter != (self.heartbeat_counter + 1) % 256:
                    self.error("heartbeat_counter_jump")
                self.heartbeat_repeats = 0
        self.heartbeat_counter = counter
        self._count(time_s)
        if not data_module:
            self.last_frame_s = time_s

    def rate_hz(self, now_s: float) -> float:
        recent = [t for t in self._times if t >= now_s - self.window_s]
        if len(recent) < 2:
            return 0.0
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-9)

    def health(self, now_s: float) -> ModuleHealth:
        age = now_s - self.last_frame_s
        frozen = self.heartbeat_repeats >= 2
        problems: list[tuple[Level, str]] = []
        if self.frames == 0:
            problems.append((Level.STALE, "no frames yet"))
        elif age > self.stale_after_s:
            problems.append((Level.STALE, f"last frame {age:.2f} s ago (stale after {self.stale_after_s:.2f} s)"))
        if frozen:
            problems.append((Level.ERROR, f"heartbeat counter frozen at {self.heartbeat_counter}"))
        if self.errors:
            problems.append((Level.WARN, "decode errors: " + ", ".join(f"{k} {v}" for k, v in sorted(self.errors.items()))))
        level = max((lv for lv, _ in problems), default=Level.OK)
        message = "; ".join(m for _, m in problems) or "ok"
        return ModuleHealth(self.name, level, message, self.frames, self.rate_hz(now_s), self.expected_rate_hz, age,
                            dict(self.errors), self.heartbeat_counter, frozen)


@dataclass
class BusMonitor:
    """Counts of what belongs to no module: all frames, unknown ids, and frames with our own (the GNC's) ids.

    `own_id_errors` counts, by kind, frames carrying an id the GNC sends
    (RudderCommand, WingCommand, Heartbeat_GNC) that fail to decode or whose
    checksum is wrong: another sender or a corrupted echo of ours.
    """

    frames: int = 0
    unknown_ids: int = 0
    own_id_frames: int = 0
    own_id_errors: Counter[str] = field(default_factory=Counter)
