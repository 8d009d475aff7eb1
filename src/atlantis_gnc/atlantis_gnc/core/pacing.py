"""Which GPS fixes pace the GNC step: the loop runs on samples, not on a timer.

The GNC computer steps at `gnc_period_s` (the paper's 5 Hz); the GPS may send
fixes faster (ours: 10 Hz). A fix paces a step when its stamp is at least
``gnc_period_s - tolerance_s`` after the stamp of the last fix that paced one:
with a 10 Hz GPS, a 0.2 s period and a 0.05 s tolerance, every other fix. With
a GPS at the GNC rate every fix paces; a lost fix shifts the phase by one GPS
period and never doubles a step. The rule reads only stamps, so every party
that sees the same fixes (line_guidance, and plant_sim when it runs in
lockstep) agrees on which ones pace.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FixPacer"]


@dataclass
class FixPacer:
    """Decides, fix by fix (stamps in ns, increasing), which ones start a GNC step."""

    gnc_period_s: float
    tolerance_s: float
    last_paced_ns: int | None = None

    def __post_init__(self) -> None:
        if not (self.gnc_period_s > 0 and 0 <= self.tolerance_s < self.gnc_period_s):
            raise ValueError(f"FixPacer needs gnc_period_s > 0 and 0 <= tolerance_s < gnc_period_s; "
                             f"found {self.gnc_period_s!r} and {self.tolerance_s!r}")
        self._min_gap_ns = round((self.gnc_period_s - self.tolerance_s) * 1e9)

    def paces(self, stamp_ns: int) -> bool:
        """True when the fix stamped `stamp_ns` starts a GNC step (and it is then remembered)."""
        if self.last_paced_ns is not None and stamp_ns - self.last_paced_ns < self._min_gap_ns:
            return False
        self.last_paced_ns = int(stamp_ns)
        return True

    def reset(self) -> None:
        self.last_paced_ns = None
