"""The reference governor (core.control.governor): intercepts within the rate limit, monotone to 0, the LQR near the line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from atlantis_gnc.core.control import ControlInput, ControlLoop, LqgController, design_controller
from atlantis_gnc.core.control.governor import DEFAULT_GOVERNOR, GovernorSettings, ReferenceGovernor, offset_direction
from atlantis_gnc.core.design.large_signal import return_from
from atlantis_gnc.core.model import Normalization
from atlantis_gnc.core.navigation import Phase
from atlantis_gnc.tools import design as tool
from harness.gnc_systems import boat_model, with_kalman_gain

RATE = math.radians(25.0)
V = 2.0
PARAMS = Path(__file__).resolve().parents[1] / "params" / "lqg_controller.yaml"


@pytest.fixture(scope="module")
def model():
    return with_kalman_gain(boat_model(damping=0.0).replace(normalization=Normalization.EXACT))


@pytest.fixture(scope="module")
def tight(model):
    """y_max 0.1 m: its margins pass, and the LQR alone limit-cycles from 5 and 10 m (test_large_signal.py)."""
    return design_controller(model, cross_track_max=tool.normalized_cross_track_max(0.1, V, model.normalization),
                             rudder_rate_max_rad_s=RATE)


def fly(design, start_m: float, *, governor: GovernorSettings | None, seconds: float = 150.0):
    """The design on its own model from `start_m`: (cross-track m, raw commands rad/s, references) per step."""
    m = design.model
    x = np.linalg.pinv(m.c) @ np.array([start_m / V**2, 0.0, 0.0])
    controller = LqgController(design)
    shaper = ReferenceGovernor(design, governor) if governor is not None else None
    ys, raws, refs = [], [], []
    for _ in range(round(seconds / m.dt_s)):
        y = m.c @ x
        result = controller.step(y if shaper is None else shaper.shift(controller, y, V))
        ys.append(float(y[0]) * V**2)
        raws.append(result.raw_rudder_rate_rad_s)
        refs.append(0.0 if shaper is None else shaper.reference)
        x = m.a @ x + m.b[:, 0] * result.rudder_rate_rad_s
    return np.array(ys), np.array(raws), np.array(refs)


def test_from_10_m_the_governed_loop_comes_back_within_the_rate_limit_where_the_lqr_alone_does_not(tight):
    y, raw, _ = fly(tight, 10.0, governor=DEFAULT_GOVERNOR)
    assert np.max(np.abs(raw)) <= RATE * 1.001  # what the LQR asks for, before the actuator's clip
    assert np.max(np.abs(y[-150:])) < 0.05 and np.min(y) > -0.5  # back, and no overshoot of metres
    y_alone, raw_alone, _ = fly(tight, 10.0, governor=None)
    assert np.max(np.abs(raw_alone)) > 2 * RATE and np.max(np.abs(y_alone[-150:])) > 2.0  # the limit cycle
    assert return_from(tight, 10.0).returned and not return_from(tight, 10.0, governor=None).returned


@pytest.mark.parametrize("start_m", [5.0, -10.0])
def test_the_reference_moves_monotonically_to_zero_and_stays_there(tight, start_m):
    _, _, r = fly(tight, start_m, governor=DEFAULT_GOVERNOR)
    assert r[0] != 0.0 and np.sign(r[0]) == np.sign(start_m)
    assert np.all(np.abs(np.diff(np.abs(r))) >= 0.0) and np.all(np.diff(np.abs(r)) <= 0.0)
    assert np.all(r * np.sign(start_m) >= 0.0)
    zero = int(np.flatnonzero(r == 0.0)[0])
    assert 0 < zero < len(r) - 100 and np.all(r[zero:] == 0.0)


def test_near_the_line_the_governed_loop_is_the_plain_lqg(tight):
    """Small errors: every decision of the governed ControlLoop equals the loop without it, bit for bit."""
    rng = np.random.default_rng(5)
    governed = ControlLoop(tight)
    plain = ControlLoop(tight, governor=GovernorSettings(enabled=False), cross_track_limit_m=1e9)
    for k in range(60):
        yn, psin = float(rng.normal(0, 0.003)), float(rng.normal(0, 0.002))
        e = ControlInput(stamp_ns=k * 200_000_000, valid=True, phase=Phase.TRACKING, line_id=1, normalization=1,
                         cross_track_m=yn * V**2, azimuth_error_rad=psin * V, rudder_angle_rad=float(rng.normal(0, 0.002)),
                         cross_track_normalized=yn, azimuth_error_normalized=psin, speed_mps=V, normalization_speed_mps=V)
        a, b = governed.step(e, e.stamp_ns), plain.step(e, e.stamp_ns)
        assert a is not None and b is not None and a.reference == 0.0
        assert a.rudder_rate_rad_s == b.rudder_rate_rad_s
        np.testing.assert_array_equal(a.x_hat, b.x_hat)
    assert governed.governor is not None and governed.governor.captures == 0


def test_a_pure_offset_is_admissible_at_its_own_reference_and_zero_is_not_from_far(tight):
    g = ReferenceGovernor(tight)
    v = offset_direction(tight)
    np.testing.assert_allclose(tight.model.c @ v[:tight.model.n_states], [1.0, 0.0, 0.0], atol=1e-6)
    r = 10.0 / V**2
    lo, hi = g.feasible_interval(v * r, V)
    assert lo <= r <= hi and not lo <= 0.0 <= hi  # held at the offset: u = 0; the whole offset at once: too much rate
    near = 0.1 / V**2
    lo, hi = g.feasible_interval(v * near, V)
    assert lo <= 0.0 <= hi


def test_the_governor_starts_a_far_line_at_an_admissible_reference_and_the_estimate_at_the_offset(tight):
    loop = ControlLoop(tight)
    yn = 10.0 / V**2
    e = ControlInput(stamp_ns=0, valid=True, phase=Phase.TRACKING, line_id=1, normalization=1, cross_track_m=10.0,
                     azimuth_error_rad=0.0, rudder_angle_rad=0.0, cross_track_normalized=yn, speed_mps=V,
                     normalization_speed_mps=V)
    d = loop.step(e, 0)
    assert d is not None and 0.0 < d.reference < yn
    assert abs(d.rudder_rate_rad_s) <= RATE and d.y is not None and d.y[0] == yn  # it reports what was measured
    assert loop.controller.x_hat[0] != 0.0  # the estimate starts at the offset the reference leaves to close


@pytest.mark.parametrize("change, match", [
    ({"horizon_steps": 1}, "horizon_steps must be an integer >= 2; found 1"),
    ({"horizon_steps": 2.0}, "horizon_steps must be an integer >= 2; found 2.0"),
    ({"rudder_rate_fraction": 0.0}, r"rudder_rate_fraction must be in \(0, 1\]; found 0.0"),
    ({"rudder_angle_max_rad": math.nan}, r"rudder_angle_max_rad must be in \(0, pi/2\); found nan"),
    ({"azimuth_max_rad": 2.0}, r"azimuth_max_rad must be in \(0, pi/2\); found 2.0"),
    ({"enabled": 1}, "enabled must be a bool; found 1"),
])
def test_bad_settings_are_refused(change, match):
    with pytest.raises(ValueError, match=match):
        GovernorSettings(**change)


def test_the_node_parameter_file_gives_the_default_settings():
    values = yaml.safe_load(PARAMS.read_text())["/**/lqg_controller"]["ros__parameters"]
    assert GovernorSettings.from_parameters(values) == DEFAULT_GOVERNOR
    with pytest.raises(ValueError, match="the controller's parameters have no governor_horizon_steps; it has"):
        GovernorSettings.from_parameters({k: v for k, v in values.items() if k != "governor_horizon_steps"})
