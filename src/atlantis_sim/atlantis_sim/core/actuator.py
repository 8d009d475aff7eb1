"""The simulated rudder actuator: the DBC's contract (RudderCommand, 0x200), with a modelled latency.

A valid RudderCommand frame (checked by atlantis_can_bridge.core.rudder_frame:
checksum right, counter differing from the last valid frame's) takes effect
`latency_s` after it reached the actuator (in lockstep: after the fix it
answers, so the result does not depend on how long the GNC computer took in
wall time); the actuator then slews at that rate until the next one. Modes
CONTROL, OPEN_LOOP and SAFE (the bridge's failsafe, whose rate the bridge
computed to centre the rudder) are rate commands; HOLD is rate 0.

Without a valid frame for `timeout_s` the actuator centres the rudder on its
own, at a bounded rate from its own angle sensor::

    rate = clip(-angle / centring_time_constant_s, -centring_rate_max_rad_s, +centring_rate_max_rad_s)

(a first-order return to centre, rate-limited), until the next valid frame.
Frames it refused (bad checksum, repeated counter, undecodable) are counted,
and its heartbeat status says so for `refusal_window_s` after each. Times are
sim seconds, angles radians.
"""

from __future__ import annotations

import bisect
import enum
import math
from collections import deque
from dataclasses import dataclass, field

from atlantis_can_bridge.core.command_gate import CommandMode

from .errors import SimModuleError

__all__ = ["RudderActuator", "ModuleStatus", "RATE_MODES", "centring_rate_rad_s"]

RATE_MODES = frozenset({CommandMode.CONTROL, CommandMode.OPEN_LOOP, CommandMode.SAFE})
"""Modes whose rate the actuator applies; HOLD (1) is rate 0."""
_EPS_S = 1e-9


class ModuleStatus(enum.IntEnum):
    """The `status` of a simulated module's heartbeat (DBC Heartbeat_*.status, 0-3)."""

    OK = 0
    ON_ITS_OWN = 1
    """No valid command for its timeout: the module acts on its own contract (rudder centring, wing feathered)."""
    REFUSING = 2
    """It refused a command frame (checksum, counter, undecodable) in the last refusal window."""


def centring_rate_rad_s(angle_rad: float, *, time_constant_s: float, rate_max_rad_s: float) -> float:
    """The actuator's own return to centre: clip(-angle / tau, +-rate_max) (rad/s; 0 for a non-finite angle)."""
    if not math.isfinite(angle_rad):
        return 0.0
    return max(-rate_max_rad_s, min(rate_max_rad_s, -angle_rad / time_constant_s))


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise SimModuleError(f"actuator {name} must be positive; found {value!r}")


@dataclass
class RudderActuator:
    """Commanded rate over time: `command(...)` for a valid frame, `refuse(...)` for a refused one,
    `rate_at(t, angle)` for the integration step that starts at t."""

    latency_s: float
    timeout_s: float
    centring_time_constant_s: float = 0.5
    centring_rate_max_rad_s: float = math.radians(10.0)
    refusal_window_s: float = 1.0
    pending: deque[tuple[float, int, float]] = field(default_factory=deque)  # (effect s, rank, rate rad/s)
    rate_rad_s: float = 0.0
    last_valid_s: float = -math.inf
    timed_out: bool = True
    timeouts: int = 0
    refused: int = 0
    last_refused_s: float = -math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.latency_s) and self.latency_s >= 0):
            raise SimModuleError(f"actuator latency_s must be >= 0; found {self.latency_s!r}")
        _positive("timeout_s", self.timeout_s)
        _positive("centring_time_constant_s", self.centring_time_constant_s)
        _positive("centring_rate_max_rad_s", self.centring_rate_max_rad_s)
        _positive("refusal_window_s", self.refusal_window_s)

    def command(self, rudder_rate_rad_s: float, mode: int, *, received_s: float, in_step: bool = True) -> None:
        """A valid frame that reached the actuator at sim time `received_s` (mode: CommandMode values).

        `in_step` False for a frame that answers no lockstep step (the bridge's own safe command): at the same
        effect time as a step's answer it acts first, so the answer is in force after it, whatever their order.
        """
        rate = float(rudder_rate_rad_s) if int(mode) in RATE_MODES and math.isfinite(rudder_rate_rad_s) else 0.0
        # in effect-time order (lockstep applies a late answer at its fix's time, before frames that came meanwhile)
        bisect.insort(self.pending, (received_s + self.latency_s, int(in_step), rate), key=lambda p: (p[0], p[1]))

    def refuse(self, *, received_s: float) -> None:
        """A frame the actuator refused at sim time `received_s`: counted, shown in the heartbeat status."""
        self.refused += 1
        self.last_refused_s = max(self.last_refused_s, received_s)

    def rate_at(self, time_s: float, angle_rad: float = 0.0) -> float:
        """The rate (rad/s) the rudder slews at from `time_s` on, `angle_rad` being its own sensor's angle."""
        while self.pending and self.pending[0][0] <= time_s + _EPS_S:
            self.last_valid_s, _, self.rate_rad_s = self.pending.popleft()
            self.timed_out = False
        if not self.timed_out and time_s - self.last_valid_s > self.timeout_s + _EPS_S:
            self.timed_out = True
            self.timeouts += 1
        if self.timed_out:
            return centring_rate_rad_s(angle_rad, time_constant_s=self.centring_time_constant_s,
                                       rate_max_rad_s=self.centring_rate_max_rad_s)
        return self.rate_rad_s

    def status_at(self, time_s: float) -> ModuleStatus:
        """The heartbeat status at `time_s`: REFUSING over ON_ITS_OWN (centring after a timeout) over OK.

        At power-up, before any valid frame, it is OK: the rudder is centred and waits for commands.
        """
        if time_s - self.last_refused_s <= self.refusal_window_s + _EPS_S:
            return ModuleStatus.REFUSING
        return ModuleStatus.ON_ITS_OWN if self.timed_out and self.timeouts else ModuleStatus.OK
