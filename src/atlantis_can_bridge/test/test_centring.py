"""The centring law: the safe action's rate from the measured rudder angle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from atlantis_can_bridge.core.centring import AngleHistory, CentringLaw, centring_rate_rad_s

LAW = CentringLaw(time_constant_s=1.0, rate_max_rad_s=0.1745, deadband_rad=0.0087, angle_max_age_s=0.1)


def rate(angle: float) -> float:
    return centring_rate_rad_s(angle, time_constant_s=1.0, rate_max_rad_s=0.1745, deadband_rad=0.0087)


def test_proportional_below_the_bound_clipped_above_zero_in_the_deadband():
    assert rate(0.1) == pytest.approx(-0.1) and rate(-0.05) == pytest.approx(0.05)
    assert rate(0.4) == -0.1745 and rate(-0.4) == 0.1745
    assert rate(0.0087) == 0.0 and rate(-0.005) == 0.0 and rate(0.0) == 0.0
    assert rate(0.0088) == pytest.approx(-0.0088)


def test_held_for_a_command_cycle_it_centres_without_overshoot():
    """The actuator keeps each rate for the 0.2 s cycle: the angle shrinks monotonically into the deadband."""
    for start in (0.436, -0.3, 0.05):
        angle, angles = start, [start]
        for _ in range(60):
            angle += 0.2 * rate(angle)
            angles.append(angle)
        assert all(abs(b) <= abs(a) and (b == 0 or np.sign(b) == np.sign(start)) for a, b in zip(angles[:-1], angles[1:], strict=True))
        assert abs(angles[-1]) <= 0.0087


def test_the_law_uses_only_a_fresh_angle():
    r = LAW.rate(0.2, angle_age_s=0.01)
    assert r.rate_rad_s == pytest.approx(-0.1745) and r.angle_rad == 0.2 and "centring from +0.2000 rad" in r.reason
    stale = LAW.rate(0.2, angle_age_s=0.5)
    assert stale.rate_rad_s == 0.0 and "stale" in stale.reason and "rate 0" in stale.reason
    none = LAW.rate(None, angle_age_s=math.inf)
    assert none.rate_rad_s == 0.0 and "no measured rudder angle" in none.reason
    assert LAW.rate(math.nan, 0.0).rate_rad_s == 0.0
    assert LAW.rate(0.2, math.nan).rate_rad_s == 0.0  # an age that cannot be compared is not fresh


@pytest.mark.parametrize("field, value, match", [
    ("time_constant_s", 0.0, "time_constant_s must be positive"),
    ("rate_max_rad_s", math.inf, "rate_max_rad_s must be positive and finite"),
    ("angle_max_age_s", -1.0, "angle_max_age_s must be positive"),
    ("deadband_rad", -0.1, "deadband_rad must be >= 0"),
])
def test_bad_parameters_are_refused(field, value, match):
    values = {"time_constant_s": 1.0, "rate_max_rad_s": 0.1, "deadband_rad": 0.0, "angle_max_age_s": 0.1, field: value}
    with pytest.raises(ValueError, match=match):
        CentringLaw(**values)


def test_the_angle_at_a_commands_stamp_is_the_one_measured_then_not_the_latest_received():
    history = AngleHistory(size=4)
    assert history.latest() is None and history.at(1.0) is None
    for k in range(6):
        history.add(1.0 + 0.01 * k, 0.1 * k)
    assert history.latest() == (1.05, pytest.approx(0.5))
    assert history.at(1.03) == (1.03, pytest.approx(0.3))  # the fix's own step, whatever came after it
    assert history.at(1.035) == (1.03, pytest.approx(0.3))
    assert history.at(1.015) is None  # older than the history keeps: no angle, so rate 0 (never a guess)
