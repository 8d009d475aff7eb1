"""The simulated wing module: the DBC's WingCommand contract (0x210).

A WingCommand frame is valid when it decodes through the DBC (mode 0 TRIM or
1 FEATHER), its CRC-8 (SAE J1850, as RudderCommand's: over the frame id's low
byte and data bytes 0-2, in byte 3) is right and its counter differs from the
last valid frame's: atlantis_can_bridge.core.wing_frame checks it, as the
rudder actuator's frames are checked by core.rudder_frame. TRIM: the tail trims the wing to the apparent wind (the
plant's self-trimming wing sail); FEATHER: the wing weathercocks, no thrust,
tail angle 0.

Contract: without a valid frame for `timeout_s` (3 s) the wing feathers, until
the next valid frame. At power-up the wing trims and waits `first_frame_grace_s`
for a first valid frame before that rule applies (the GNC computer's bridge
comes up after the wing; its first frame may come late), so the 3 s count
starts at the first valid frame, or at the end of the grace if none came.
`timeout_s` 0 turns the contract's timeout off (a graph whose GNC side sends
no WingCommand). Times are sim seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from atlantis_can_bridge.core.wing_frame import WING_COMMAND, WingCommandReceiver, WingMode

from .actuator import ModuleStatus
from .errors import SimModuleError

__all__ = ["WingModule", "WingMode", "WingCommandReceiver", "WING_COMMAND"]

_EPS_S = 1e-9


@dataclass
class WingModule:
    """The wing's mode over time: `command(mode, at_s)` for each valid frame, `mode_at(t)` for the plant."""

    timeout_s: float = 3.0
    first_frame_grace_s: float = 5.0
    refusal_window_s: float = 1.0
    commanded: WingMode = WingMode.TRIM
    last_valid_s: float = -math.inf
    timed_out: bool = False
    timeouts: int = 0
    last_refused_s: float = -math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout_s) and self.timeout_s >= 0):
            raise SimModuleError(f"wing timeout_s must be >= 0 (0: no timeout); found {self.timeout_s!r}")
        if not (math.isfinite(self.first_frame_grace_s) and self.first_frame_grace_s >= 0):
            raise SimModuleError(f"wing first_frame_grace_s must be >= 0; found {self.first_frame_grace_s!r}")
        if not (math.isfinite(self.refusal_window_s) and self.refusal_window_s > 0):
            raise SimModuleError(f"wing refusal_window_s must be positive; found {self.refusal_window_s!r}")

    def command(self, mode: WingMode | int, *, at_s: float) -> None:
        """A valid frame, taking effect at sim time `at_s` (times given in increasing order)."""
        self.commanded = WingMode(int(mode))
        self.last_valid_s = at_s
        self.timed_out = False

    def refuse(self, *, at_s: float) -> None:
        self.last_refused_s = max(self.last_refused_s, at_s)

    def deadline_s(self) -> float:
        """When the wing feathers on its own if no valid frame comes first (inf: never)."""
        if self.timeout_s == 0:
            return math.inf
        if self.last_valid_s == -math.inf:
            return self.first_frame_grace_s + self.timeout_s
        return self.last_valid_s + self.timeout_s

    def mode_at(self, time_s: float) -> WingMode:
        """The mode the wing is in at `time_s` (FEATHER once the contract's deadline has passed)."""
        if not self.timed_out and time_s > self.deadline_s() + _EPS_S:
            self.timed_out = True
            self.timeouts += 1
        return WingMode.FEATHER if self.timed_out else self.commanded

    def status_at(self, time_s: float) -> ModuleStatus:
        if time_s - self.last_refused_s <= self.refusal_window_s + _EPS_S:
            return ModuleStatus.REFUSING
        return ModuleStatus.ON_ITS_OWN if self.timed_out else ModuleStatus.OK
