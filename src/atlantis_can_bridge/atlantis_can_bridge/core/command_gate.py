"""The last gate before the rudder actuator: nothing garbage reaches the boat.

A rudder-rate command from a GNC node is sent only when it is finite, known
(mode CONTROL, HOLD, OPEN_LOOP or SAFE) and fresh (its stamp, the time of the
measurement it answers, at most `max_age_s` old); it is clamped to the actuator's
rate limit (the DBC's range of RudderCommand.rudder_rate_rad_s). A SAFE
command's own rate is ignored: the gate sends the centring rate the caller
computed from the measured rudder angle (`core.centring`). When no valid
command has come for `timeout_s` (the node's deadline timer says when), the
gate gives the safe command: mode SAFE at the centring rate, and says why.
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import dataclass, field

from .centring import CentringRate

__all__ = ["CommandMode", "GateDecision", "RudderCommandGate"]


class CommandMode(enum.IntEnum):
    """atlantis_msgs/RudderCommand modes; the DBC's RudderCommand.mode."""

    CONTROL = 0
    HOLD = 1
    OPEN_LOOP = 2
    SAFE = 3



def stamp_refusal(stamp_s: float, now_s: float, max_age_s: float) -> str | None:
    """Why a command stamped `stamp_s` is refused at `now_s` ("stale", "from_the_future"), or None: fresh."""
    if not math.isfinite(stamp_s) or now_s - stamp_s > max_age_s:
        return "stale"
    if stamp_s - now_s > max_age_s:
        return "from_the_future"
    return None

@dataclass(frozen=True)
class GateDecision:
    """What goes on the bus: rate rad/s, mode; `safe` when it is the safe command (mode SAFE),
    `own` when the bridge sends it on its own (command loss), not for a command received."""

    rudder_rate_rad_s: float
    mode: CommandMode
    safe: bool
    clamped: bool
    reason: str
    own: bool = False


@dataclass
class RudderCommandGate:
    """Checks, clamps and times out rudder-rate commands. Times in seconds on the bridge's clock."""

    rate_limit_rad_s: float
    timeout_s: float
    max_age_s: float
    last_valid_s: float = -math.inf
    last: GateDecision | None = None
    rejected: Counter[str] = field(default_factory=Counter)
    clamped: int = 0
    safe_sent: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_limit_rad_s) and self.rate_limit_rad_s > 0):
            raise ValueError(f"rate_limit_rad_s must be positive; found {self.rate_limit_rad_s!r}")
        for name in ("timeout_s", "max_age_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive; found {value!r}")

    commanded_safe: int = 0

    def command(self, rudder_rate_rad_s: float, mode: int, stamp_s: float, now_s: float,
                centring: CentringRate | None = None) -> GateDecision | None:
        """A command as received; None when it is rejected (nothing is sent for it).

        `centring` is the centring rate for a SAFE command (rate 0 when None).
        """
        try:
            checked_mode = CommandMode(mode)
        except ValueError:
            self.rejected["unknown_mode"] += 1
            return None
        if not math.isfinite(rudder_rate_rad_s) and checked_mode is not CommandMode.SAFE:
            self.rejected["non_finite"] += 1
            return None
        refusal = stamp_refusal(stamp_s, now_s, self.max_age_s)
        if refusal is not None:
            self.rejected[refusal] += 1
            return None
        if checked_mode is CommandMode.SAFE:
            self.last_valid_s = now_s
            self.commanded_safe += 1
            self.last = self._centring(centring, "commanded by the GNC", own=False)
            return self.last
        rate = rudder_rate_rad_s if checked_mode is not CommandMode.HOLD else 0.0
        clamped = abs(rate) > self.rate_limit_rad_s
        if clamped:
            self.clamped += 1
            rate = math.copysign(self.rate_limit_rad_s, rate)
        self.last_valid_s = now_s
        self.last = GateDecision(rate, checked_mode, False, clamped, "clamped to the actuator limit" if clamped else "")
        return self.last

    def expired(self, now_s: float) -> bool:
        return now_s - self.last_valid_s > self.timeout_s

    def safe(self, now_s: float, centring: CentringRate | None = None) -> GateDecision:
        """The bridge's own safe command (command loss): mode SAFE at the centring rate, with why."""
        self.safe_sent += 1
        since = now_s - self.last_valid_s
        cause = "no valid command yet" if not math.isfinite(since) else f"no valid command for {since:.2f} s"
        self.last = self._centring(centring, cause, own=True)
        return self.last

    def _centring(self, centring: CentringRate | None, cause: str, *, own: bool) -> GateDecision:
        rate = 0.0 if centring is None else centring.rate_rad_s
        how = "no centring rate: rate 0" if centring is None else centring.reason
        clamped = abs(rate) > self.rate_limit_rad_s
        if clamped:
            rate = math.copysign(self.rate_limit_rad_s, rate)
        return GateDecision(rate, CommandMode.SAFE, True, clamped, f"{cause}; {how}", own=own)
