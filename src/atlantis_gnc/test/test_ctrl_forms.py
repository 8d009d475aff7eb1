"""The two estimator forms, the command actually sent, anti-windup and resets."""

import numpy as np
import pytest

from atlantis_gnc.core.common import DesignError
from atlantis_gnc.core.control import DisturbanceSpec, discretize, normalized_kinematic_model
from atlantis_gnc.core.control.lqg import (
    ControllerKind,
    EstimatorForm,
    LqgController,
    LqgSequenceError,
    design_controller,
    lqg_step,
)
from harness.gnc_systems import boat_model, with_kalman_gain

RATE = 0.4363




@pytest.fixture(scope="module")
def model():
    plant = boat_model(damping=0.0)
    return with_kalman_gain(plant)


def _design(model, *, form, augmented, limit=None):
    return design_controller(model, cross_track_max=0.05, rudder_rate_max_rad_s=RATE, rudder_rate_limit_rad_s=limit,
                             form=form, disturbances=DisturbanceSpec() if augmented else None)


@pytest.mark.parametrize("augmented", [False, True])
def test_current_form_is_measurement_update_then_command(model, augmented):
    design = _design(model, form=EstimatorForm.CURRENT, augmented=augmented)
    a, b, c, g, k = design.matrices()
    m = -np.linalg.solve(a, g)
    rng = np.random.default_rng(3)
    x_prior, y = rng.standard_normal(design.n_estimates) * 1e-4, rng.standard_normal(3) * 1e-4
    result = lqg_step(design, x_prior, y)
    assert not result.saturated
    d = model.d
    u = -(k @ (x_prior + m @ (y - c @ x_prior)))[0] / (1.0 - (k @ m @ d)[0, 0])
    x_post = x_prior + m @ (y - c @ x_prior - d[:, 0] * u)
    assert result.rudder_rate_rad_s == pytest.approx(u, abs=1e-14)
    np.testing.assert_allclose(result.x_hat_filtered, x_post, atol=1e-14)
    np.testing.assert_allclose(result.x_hat_next, a @ x_post + b[:, 0] * u, atol=1e-14)


@pytest.mark.parametrize("augmented", [False, True])
def test_both_forms_propagate_the_estimate_identically_for_a_given_command(model, augmented):
    """M = -A^-1 G: the current form's prior obeys eq. 31 exactly; only the command differs."""
    pred = _design(model, form=EstimatorForm.PREDICTOR, augmented=augmented)
    curr = _design(model, form=EstimatorForm.CURRENT, augmented=augmented)
    np.testing.assert_allclose(np.sort_complex(pred.estimator_poles()), np.sort_complex(curr.estimator_poles()))
    rng = np.random.default_rng(4)
    c1, c2 = LqgController(pred), LqgController(curr)
    for _ in range(30):
        y = rng.standard_normal(3) * 0.01
        u_sent = float(rng.uniform(-0.1, 0.1))
        c1.step(y, hold=True)
        c1.command_sent(u_sent)
        c2.step(y, hold=True)
        c2.command_sent(u_sent)
        np.testing.assert_allclose(c1.x_hat, c2.x_hat, atol=1e-12)


@pytest.mark.parametrize("form", list(EstimatorForm))
def test_command_sent_redoes_the_propagation_with_that_command(model, form):
    design = _design(model, form=form, augmented=True)
    rng = np.random.default_rng(5)
    controller = LqgController(design)
    controller.x_hat = rng.standard_normal(design.n_estimates) * 0.01
    prior = controller.x_hat.copy()
    y = rng.standard_normal(3) * 0.01
    computed = controller.step(y)
    controller.command_sent(computed.rudder_rate_rad_s)  # idempotent with the computed command
    np.testing.assert_allclose(controller.x_hat, computed.x_hat_next)
    controller.command_sent(0.0)
    # as if the estimator had known the command 0 when it stepped
    a, b, c, g, _ = design.matrices()
    innovation = y - c @ prior
    if form is EstimatorForm.PREDICTOR:
        expected = a @ prior - g @ innovation
    else:
        expected = a @ (prior - np.linalg.solve(a, g) @ innovation)
    n = model.n_states
    np.testing.assert_allclose(controller.x_hat[:n], expected[:n], atol=1e-12)


def test_command_sent_needs_a_step(model):
    controller = LqgController(_design(model, form=EstimatorForm.CURRENT, augmented=True))
    with pytest.raises(LqgSequenceError, match="found no step since the last reset or predict"):
        controller.command_sent(0.0)
    controller.step(np.zeros(3))
    controller.predict(0.0)
    with pytest.raises(LqgSequenceError, match="command_sent corrects the last step"):
        controller.command_sent(0.0)


@pytest.mark.parametrize("form", list(EstimatorForm))
def test_disturbances_keep_estimating_while_saturating_freeze_while_holding_and_stay_bounded(model, form):
    design = _design(model, form=form, augmented=True, limit=0.01)
    n = model.n_states
    controller = LqgController(design)
    far = np.array([0.5, 0.0, 0.0])
    controller.step(far)
    before = controller.x_hat[n:].copy()
    result = controller.step(far)  # far off: saturates; the estimate propagates with the command sent
    assert result.saturated and not result.disturbances_frozen
    assert result.moved_rudder_rate_rad_s == result.rudder_rate_rad_s == -0.01
    assert np.any(controller.x_hat[n:] != before)
    held = LqgController(_design(model, form=form, augmented=True))
    held.step(np.array([0.001, 0.0, 0.002]), hold=True)
    np.testing.assert_array_equal(held.x_hat[n:], 0.0)
    # a measurement that never agrees with the model: the estimates clamp at their limits
    limit = design.augmentation.limit
    stuck = LqgController(_design(model, form=form, augmented=True))
    for _ in range(2000):
        stuck.step(np.array([0.0, 0.0, 0.4]))
    assert np.all(np.abs(stuck.x_hat[n:]) <= limit + 1e-15)
    for _ in range(50):
        stuck.predict(0.0)
    assert np.all(np.abs(stuck.x_hat[n:]) <= limit + 1e-15)


def test_reset_can_keep_the_trim(model):
    design = _design(model, form=EstimatorForm.CURRENT, augmented=True)
    controller = LqgController(design)
    for _ in range(20):
        controller.step(np.array([0.0, 0.0, 0.01]))
    trim = controller.disturbance_estimates["rudder_trim"]
    assert trim != 0.0
    controller.reset(keep=("rudder_trim",))
    assert controller.disturbance_estimates == {"rudder_trim": trim, "cross_track_drift": 0.0}
    assert not controller.x_hat[: model.n_states].any()
    controller.reset()
    assert not controller.x_hat.any()
    with pytest.raises(ValueError, match=r"found \['heading_bias'\]"):
        controller.reset(keep=("heading_bias",))


def test_kinematic_lqr_refuses_an_estimator_form():
    model = discretize(normalized_kinematic_model())
    with pytest.raises(DesignError, match="a kinematic LQR has no estimator"):
        design_controller(model, cross_track_max=0.05, rudder_rate_max_rad_s=RATE, kind=ControllerKind.KINEMATIC_LQR,
                          form=EstimatorForm.CURRENT)


def test_rate_limit_beyond_the_actuator_is_refused(model):
    with pytest.raises(DesignError, match="at most the actuator's 0.4364 rad/s"):
        design_controller(model, cross_track_max=0.05, rudder_rate_max_rad_s=0.5)
