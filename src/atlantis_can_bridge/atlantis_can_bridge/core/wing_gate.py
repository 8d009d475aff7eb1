"""The wing's command gate: what mode the bridge sends the wing, and why.

A WingCommand from a GNC node is taken when its mode is known and its stamp
fresh (at most `max_age_s` old, not from the future); refusals are counted by
kind. The wing trims itself (TRIM) until told otherwise. On command loss (no
valid rudder command: the GNC is gone) the bridge feathers it after
`command_loss_feather_s`; when commands come back, the last commanded mode
returns.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from .command_gate import stamp_refusal
from .wing_frame import WingMode

__all__ = ["WingCommandGate"]


@dataclass
class WingCommandGate:
    """Checks wing commands and keeps the mode to send. Times in seconds on the bridge's clock."""

    max_age_s: float
    commanded: WingMode = WingMode.TRIM
    commanded_reason: str = "self-trimming until told otherwise"
    loss_feathered: bool = False
    loss_reason: str = ""
    rejected: Counter[str] = field(default_factory=Counter)
    accepted: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_age_s) and self.max_age_s > 0):
            raise ValueError(f"wing gate: max_age_s must be positive and finite; found {self.max_age_s!r}")

    def command(self, mode: int, stamp_s: float, now_s: float, reason: str = "") -> WingMode | None:
        """A WingCommand as received; the mode now in force, or None when it is refused."""
        try:
            checked = WingMode(mode)
        except ValueError:
            self.rejected["unknown_mode"] += 1
            return None
        refusal = stamp_refusal(stamp_s, now_s, self.max_age_s)
        if refusal is not None:
            self.rejected[refusal] += 1
            return None
        self.accepted += 1
        self.commanded = checked
        self.commanded_reason = f"commanded by the GNC: {reason}" if reason else "commanded by the GNC"
        return self.mode

    def command_lost(self, reason: str) -> None:
        """The GNC's commands are lost for longer than the feather delay: feather."""
        self.loss_feathered, self.loss_reason = True, reason

    def command_back(self) -> None:
        self.loss_feathered, self.loss_reason = False, ""

    @property
    def mode(self) -> WingMode:
        return WingMode.FEATHER if self.loss_feathered else self.commanded

    @property
    def reason(self) -> str:
        return f"feathered on command loss: {self.loss_reason}" if self.loss_feathered else self.commanded_reason
