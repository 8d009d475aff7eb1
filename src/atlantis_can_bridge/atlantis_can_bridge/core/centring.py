"""The safe action on the rudder: drive it toward centre at a bounded rate from its measured angle.

The actuator takes a slew-rate command, so "centre the rudder" is a
proportional law on the measured angle delta (rad),

    rate = clip(-delta / tau, -rate_max, +rate_max),  0 when |delta| <= deadband,

which, held for one command cycle T < tau, moves the rudder a fraction
T / tau of the way to centre without overshoot. A measured angle older than
its age limit is not used: the rate is then 0 (the rudder stays where it is),
never a rate computed from an angle the rudder may have left.

For a MODE_SAFE command from the GNC the angle is the one measured at the
command's own stamp (the fix it answers: :class:`AngleHistory`), not the
latest received: which frames the bridge had read when the command came
depends on the load, and in a lockstep simulation that made the rudder's path
after a mission's end differ from run to run.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ["centring_rate_rad_s", "CentringLaw", "CentringRate", "AngleHistory"]


def centring_rate_rad_s(angle_rad: float, *, time_constant_s: float, rate_max_rad_s: float,
                        deadband_rad: float) -> float:
    """The rate (rad/s) that drives a rudder at `angle_rad` toward centre.

    Parameters
    ----------
    angle_rad : measured rudder angle, rad (positive to port).
    time_constant_s : tau, s: the rate is -angle / tau below the limit.
    rate_max_rad_s : the bound on the rate's magnitude, rad/s.
    deadband_rad : within +-deadband the rate is 0 (no hunting around centre), rad.
    """
    if abs(angle_rad) <= deadband_rad:
        return 0.0
    return min(rate_max_rad_s, max(-rate_max_rad_s, -angle_rad / time_constant_s))


@dataclass(frozen=True)
class CentringRate:
    """A centring rate (rad/s) and how it was found, for diagnostics and the log."""

    rate_rad_s: float
    angle_rad: float | None
    reason: str


@dataclass(frozen=True)
class CentringLaw:
    """The centring law's parameters, checked once.

    time_constant_s (s), rate_max_rad_s (rad/s), deadband_rad (rad) as in
    :func:`centring_rate_rad_s`; angle_max_age_s (s): an older measured angle
    gives rate 0.
    """

    time_constant_s: float
    rate_max_rad_s: float
    deadband_rad: float
    angle_max_age_s: float

    def __post_init__(self) -> None:
        for name in ("time_constant_s", "rate_max_rad_s", "angle_max_age_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"centring law: {name} must be positive and finite; found {value!r}")
        if not (math.isfinite(self.deadband_rad) and self.deadband_rad >= 0):
            raise ValueError(f"centring law: deadband_rad must be >= 0 and finite; found {self.deadband_rad!r}")

    def rate(self, angle_rad: float | None, angle_age_s: float) -> CentringRate:
        """The rate for the latest measured angle (None: none yet) measured `angle_age_s` ago."""
        if angle_rad is None or not math.isfinite(angle_rad):
            return CentringRate(0.0, None, "no measured rudder angle: rate 0")
        if not angle_age_s <= self.angle_max_age_s:
            return CentringRate(0.0, angle_rad, f"rudder angle stale ({angle_age_s:.3f} s old, limit "
                                                f"{self.angle_max_age_s:.3f} s): rate 0")
        rate = centring_rate_rad_s(angle_rad, time_constant_s=self.time_constant_s,
                                   rate_max_rad_s=self.rate_max_rad_s, deadband_rad=self.deadband_rad)
        if abs(angle_rad) <= self.deadband_rad:
            return CentringRate(0.0, angle_rad, f"rudder at {angle_rad:+.4f} rad, within the deadband: rate 0")
        return CentringRate(rate, angle_rad, f"centring from {angle_rad:+.4f} rad at {rate:+.4f} rad/s")


class AngleHistory:
    """The last `size` measured rudder angles (stamp s, angle rad), in arrival order (stamps non-decreasing).

    One thread appends (the bridge's receiver), another reads: a read takes a snapshot of the deque.
    """

    def __init__(self, size: int = 64) -> None:
        self._samples: deque[tuple[float, float]] = deque(maxlen=size)

    def add(self, stamp_s: float, angle_rad: float) -> None:
        self._samples.append((stamp_s, angle_rad))

    def latest(self) -> tuple[float, float] | None:
        """(stamp s, angle rad) of the newest sample, or None."""
        samples = tuple(self._samples)
        return samples[-1] if samples else None

    def at(self, stamp_s: float) -> tuple[float, float] | None:
        """(stamp s, angle rad) of the newest sample stamped at or before `stamp_s`, or None (none that old kept)."""
        for sample in reversed(tuple(self._samples)):
            if sample[0] <= stamp_s:
                return sample
        return None
