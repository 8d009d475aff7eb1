"""When the bridge repeats the wing's mode: the WingCommand cycle (the DBC's 1 s), paced by the rudder commands.

While valid rudder commands flow (the GNC steps at 5 Hz), the cycle frame goes
out with the first command whose stamp reaches each point of the cycle's grid
(the multiples of `period_s` on the stamps' clock), just before that command's
frame. Its place on the bus among the GNC steps is then a function of the
stamps alone, not of when a timer happened to fire: in a lockstep simulation
(plant_sim), where the wing takes a frame at the GNC step boundary after the
step it came in, the frame acts at the same sim time on an idle and a busy
machine. The 1 s timer on the bridge's sim-time clock did not: in lockstep runs
it fired in bursts (the cycles due at 8, 9 and 10 s all at 8.0 s, then none
until 11 s), the gaps at the wing's step boundaries grew past its own 3 s
timeout, and the wing feathered for a while in one run and not in the next.

When commands stop (the bridge's command-loss deadline), the bridge's timer
sends the cycle instead, as the wing's contract still asks for a frame at
least every 3 s (the bridge feathers it after `command_loss_feather_s`).

A change of mode the GNC commands (:class:`WingChange`) goes the same way: the
controller publishes step k's WingCommand beside its rudder command, and the
bridge may take either first; sent at once, the frame reached the plant before
or after it left step k's boundary, as the load had it. It goes instead just
before the first rudder command stamped after the WingCommand (step k+1's),
so in lockstep it acts at step k+2's boundary on any machine: one GNC period
later than at once, on the boat too. Changes the bridge makes itself (command
loss, shutdown) go at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["WingCycle", "WingChange"]


@dataclass
class WingCycle:
    """The cycle's grid and the next point a command must reach. Stamps in ns on the commands' clock."""

    period_s: float
    next_due_ns: int | None = None
    """The next grid point; None before the first command (which is due)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise ValueError(f"wing cycle: period_s must be positive and finite; found {self.period_s!r}")
        self._period_ns = round(self.period_s * 1e9)

    def due_with_command(self, stamp_ns: int) -> bool:
        """A valid rudder command stamped `stamp_ns` goes out now: True when the cycle frame goes just before it.

        True for the first command and then for the first one at or past each multiple of `period_s`; a repeat
        (the same stamp again) or an older stamp is never due twice.
        """
        if self.next_due_ns is not None and stamp_ns < self.next_due_ns:
            return False
        self.next_due_ns = (stamp_ns // self._period_ns + 1) * self._period_ns
        return True


@dataclass
class WingChange:
    """A mode change the GNC commanded, waiting for the rudder command it goes with. Stamps in ns."""

    commanded_ns: int | None = None
    """The stamp of the WingCommand that changed the mode; None: nothing waits."""

    def commanded(self, stamp_ns: int) -> None:
        """The GNC changed the wing's mode at `stamp_ns` (a second change before it went keeps the first stamp)."""
        if self.commanded_ns is None:
            self.commanded_ns = stamp_ns

    def due_with_command(self, stamp_ns: int) -> bool:
        """A valid rudder command stamped `stamp_ns` goes out now: True when the change goes just before it (the first
        command stamped after the change's)."""
        return self.commanded_ns is not None and stamp_ns > self.commanded_ns

    def sent(self) -> None:
        """The wing's frame with the current mode went out (with a command, on the timer or at command loss)."""
        self.commanded_ns = None
