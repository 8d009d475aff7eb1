"""The identification pilot of section 5.1: pseudo-random maximum-rate rudder slewing.

On each straight pass the pilot slews the rudders to port or to starboard at
the maximum rate, or holds them, choosing pseudo-randomly every few GNC
periods. The choice is biased toward the move that brings the boat back
(a weak restoring law on cross-track Y, azimuth psi and rudder delta), so the
pass stays roughly straight: excursions of a few metres and azimuth up to
about 45 deg. Between lines it turns open loop with the rudder held over, as
the paper's tests do. Deterministic given its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from atlantis_gnc.core.turns import turn_rate_command

__all__ = ["PilotParameters", "IdentificationPilot"]


@dataclass(frozen=True)
class PilotParameters:
    """Levels of the pilot; SI units, angles in radians."""

    rudder_rate_rad_s: float = math.radians(25.0)
    rudder_limit_rad: float = math.radians(20.0)
    hold_min_s: float = 0.4
    hold_max_s: float = 2.0
    cross_track_excursion_m: float = 5.0
    azimuth_excursion_rad: float = math.radians(35.0)
    bias_gain: float = 2.0
    turn_rudder_angle_rad: float = math.radians(15.0)
    gnc_period_s: float = 0.2
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0 < self.hold_min_s <= self.hold_max_s:
            raise ValueError(f"pilot hold times must satisfy 0 < min <= max; found {self.hold_min_s}, {self.hold_max_s}")
        for name in ("rudder_rate_rad_s", "rudder_limit_rad", "cross_track_excursion_m", "azimuth_excursion_rad"):
            if not getattr(self, name) > 0:
                raise ValueError(f"pilot parameter {name} must be positive; found {getattr(self, name)!r}")


class IdentificationPilot:
    """`command(...)` once per GNC period gives the rudder-rate command, rad/s."""

    def __init__(self, params: PilotParameters = PilotParameters()) -> None:
        self.params = params
        self.rng = np.random.default_rng(params.seed)
        self.direction = 0
        self.until_s = -math.inf

    def restoring(self, cross_track_m: float, azimuth_error_rad: float, rudder_angle_rad: float) -> float:
        """Signed urge to slew to port (> 0) that would bring the boat back to the line."""
        p = self.params
        return -(cross_track_m / p.cross_track_excursion_m + 1.5 * azimuth_error_rad / p.azimuth_excursion_rad
                 + rudder_angle_rad / p.rudder_limit_rad)

    def command(self, time_s: float, cross_track_m: float, azimuth_error_rad: float, rudder_angle_rad: float) -> float:
        """Rudder-rate command on a straight pass."""
        p = self.params
        if time_s >= self.until_s:
            urge = self.restoring(cross_track_m, azimuth_error_rad, rudder_angle_rad)
            weights = np.exp(np.array([-1.0, 0.0, 1.0]) * p.bias_gain * urge)
            self.direction = int(self.rng.choice([-1, 0, 1], p=weights / weights.sum()))
            self.until_s = time_s + float(self.rng.uniform(p.hold_min_s, p.hold_max_s))
        if self.direction * rudder_angle_rad >= p.rudder_limit_rad:
            return 0.0
        return self.direction * p.rudder_rate_rad_s

    def turn_command(self, turn_direction: int, rudder_angle_rad: float) -> float:
        """Rudder-rate command during an open-loop turn: slew to the turn angle and hold it."""
        p = self.params
        self.until_s = -math.inf
        return turn_rate_command(rudder_angle_rad=rudder_angle_rad, target_rad=turn_direction * p.turn_rudder_angle_rad,
                                 dt_s=p.gnc_period_s, limit_rad_s=p.rudder_rate_rad_s)
