"""The simulated rudder actuator: the DBC's contract, with a modelled latency.

A valid RudderCommand frame (checked by atlantis_can_bridge.core.rudder_frame:
checksum right, counter advanced) takes effect `latency_s` after it reached
the actuator (in lockstep: after the fix it answers, so the result does not
depend on how long the GNC computer took in wall time); the actuator then
slews at that rate until the next one. Without a valid frame for
`timeout_s` it holds (rate 0). Mode HOLD is rate 0. Times are sim seconds.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, field

__all__ = ["RudderActuator"]

_HOLD_MODE = 1


@dataclass
class RudderActuator:
    """Commanded rate over time: `command(...)` when a frame is valid, `rate_at(t)` for the integration."""

    latency_s: float
    timeout_s: float
    pending: deque[tuple[float, float]] = field(default_factory=deque)
    rate_rad_s: float = 0.0
    last_valid_s: float = -math.inf
    timed_out: bool = True
    timeouts: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.latency_s) and self.latency_s >= 0):
            raise ValueError(f"actuator latency_s must be >= 0; found {self.latency_s!r}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise ValueError(f"actuator timeout_s must be positive; found {self.timeout_s!r}")

    def command(self, rudder_rate_rad_s: float, mode: int, *, received_s: float) -> None:
        """A valid frame that reached the actuator at sim time `received_s`."""
        rate = 0.0 if int(mode) == _HOLD_MODE or not math.isfinite(rudder_rate_rad_s) else float(rudder_rate_rad_s)
        # in effect-time order (lockstep applies a late answer at its fix's time, before frames that came meanwhile)
        bisect.insort(self.pending, (received_s + self.latency_s, rate), key=lambda p: p[0])

    def rate_at(self, time_s: float) -> float:
        """The rate the rudder slews at from `time_s` on (for the integration step that starts there)."""
        eps = 1e-9
        while self.pending and self.pending[0][0] <= time_s + eps:
            self.last_valid_s, self.rate_rad_s = self.pending.popleft()
            self.timed_out = False
        if not self.timed_out and time_s - self.last_valid_s > self.timeout_s + eps:
            self.timed_out = True
            self.timeouts += 1
        return 0.0 if self.timed_out else self.rate_rad_s
