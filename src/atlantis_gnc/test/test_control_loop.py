"""ControlLoop on a model identified from simulated passes, against LqgController driven by hand (no ROS).

The model comes from the offline identification core's entry point
(:func:`atlantis_gnc.core.identification.identification.identify`) on one short simulated
pilot pass (plant core + identification pilot, seeded), so the loop is tested
on the kind of model the boat runs, not only on the kinematic one.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from atlantis_gnc.core.control import (
    ControllerDesign,
    ControllerKind,
    LqgController,
    design_controller,
    discretize,
    measurement,
    normalized_kinematic_model,
)
from atlantis_gnc.core.control.control_loop import (
    CommandKind,
    ControlDecision,
    ControlInput,
    ControlLoop,
    LoopSettings,
    LoopStatus,
)
from atlantis_gnc.core.control.governor import GovernorSettings
from atlantis_gnc.core.failsafe import FailsafePolicy, HeadingHoldSettings, InnovationGate
from atlantis_gnc.core.failsafe.failsafe import FixLostAction
from atlantis_gnc.core.identification import identify
from atlantis_gnc.core.model import Normalization, StateSpaceModel
from atlantis_gnc.core.navigation import Phase, turn_rate_command
from harness.gnc_systems import pilot_records

PERIOD_NS = 200_000_000
RATE_MAX = math.radians(25.0)


@pytest.fixture(scope="module")
def identified_model() -> StateSpaceModel:
    """A 4th-order EXACT-normalized model identified from one 150 m pilot pass at 2.5 m/s (seeded, ~3 s)."""
    records = pilot_records(speeds_mps=(2.5,), passes_per_speed=1, length_m=150.0, seed=1)
    model = identify(records, p=20, order=4, normalization=Normalization.EXACT, refine_gain=False).model
    assert model.n_states == 4 and model.dt_s == pytest.approx(0.2) and int(model.normalization) == 1
    return model


@pytest.fixture(scope="module")
def design(identified_model) -> ControllerDesign:
    d = design_controller(identified_model, cross_track_max=0.15, rudder_rate_max_rad_s=RATE_MAX)
    assert d.kind is ControllerKind.LQG
    return d


def track_error(stamp_ns: int, *, yn: float = 0.0, psin: float = 0.0, delta: float = 0.0, line_id: int = 1,
                phase: Phase = Phase.TRACKING, valid: bool = True, normalization: int = 1, **extra) -> ControlInput:
    return ControlInput(stamp_ns=stamp_ns, valid=valid, phase=phase, line_id=line_id, normalization=normalization,
                        cross_track_m=yn * 6.25, azimuth_error_rad=psin * 2.5, rudder_angle_rad=delta,
                        cross_track_normalized=yn, azimuth_error_normalized=psin, **extra)


def random_errors(count: int, seed: int, *, start_ns: int = 0) -> list[ControlInput]:
    rng = np.random.default_rng(seed)
    return [track_error(start_ns + k * PERIOD_NS, yn=float(rng.normal(0, 0.05)), psin=float(rng.normal(0, 0.02)),
                        delta=float(rng.normal(0, 0.05))) for k in range(count)]


def y_of(e: ControlInput, limit_m: float = 5.0) -> np.ndarray:
    return measurement(e, normalized=True, cross_track_limit_m=limit_m)


def run(loop: ControlLoop, errors):
    """Each error stepped at its own stamp (never stale)."""
    return [loop.step(e, e.stamp_ns) for e in errors]


# --- measurements, one by one --------------------------------------------


def test_each_track_error_gives_the_lqg_command_of_the_identified_model(design):
    loop, by_hand = ControlLoop(design), LqgController(design)
    errors = random_errors(25, seed=3)
    decisions = run(loop, errors)
    for e, d in zip(errors, decisions, strict=True):
        expected = by_hand.step(y_of(e))
        assert d.kind is CommandKind.CONTROL and d.stamp_ns == e.stamp_ns
        assert d.rudder_rate_rad_s == expected.rudder_rate_rad_s and d.saturated == expected.saturated
        np.testing.assert_array_equal(d.x_hat, by_hand.x_hat)
        np.testing.assert_array_equal(d.y, y_of(e))
    assert decisions[0].status is LoopStatus.RESET and decisions[0].message == "estimator reset for line 1"
    assert all(d.status is LoopStatus.ACTIVE and d.message == "" for d in decisions[1:])
    assert any(d.rudder_rate_rad_s != 0.0 for d in decisions)
    c = loop.counters
    assert (c.steps, c.holds, c.gaps, c.predicted_periods, c.resets) == (25, 0, 0, 0, 1)


def test_the_loop_steers_back_towards_the_line(design):
    for side in (1.0, -1.0):
        loop = ControlLoop(design)
        first, second = run(loop, [track_error(k * PERIOD_NS, yn=side * 0.1) for k in range(2)])
        assert first.rudder_rate_rad_s == 0.0  # the predictor form: u(0) = -K x_hat(0|-1) = 0
        assert np.sign(second.rudder_rate_rad_s) == -side  # left of the line (Y > 0): the rudder to starboard


def test_a_far_cross_track_is_scaled_to_the_limit_before_the_estimator(design):
    # the clip (governor off); the governor's path: test_governor.py
    loop, by_hand = ControlLoop(design, cross_track_limit_m=2.0, governor=GovernorSettings(enabled=False)), LqgController(design)
    e = ControlInput(stamp_ns=0, valid=True, phase=Phase.TRACKING, line_id=1, normalization=1, cross_track_m=40.0,
                     azimuth_error_rad=0.0, rudder_angle_rad=0.0, cross_track_normalized=40.0 / 6.25)
    d = loop.step(e, 0)
    np.testing.assert_allclose(d.y, [2.0 / 6.25, 0.0, 0.0])
    assert d.rudder_rate_rad_s == by_hand.step(np.array([2.0 / 6.25, 0.0, 0.0])).rudder_rate_rad_s


# --- gaps: predicted with the command in force ------------------------------


@pytest.mark.parametrize("missing", [1, 2, 3])
def test_a_gap_of_k_periods_is_k_predictions_with_the_command_in_force_then_a_step(design, missing):
    loop, by_hand = ControlLoop(design, max_gap_periods=3, actuator_timeout_s=0.5), LqgController(design)
    errors = random_errors(6, seed=10 + missing)
    run(loop, errors[:5])
    for e in errors[:5]:
        sent = by_hand.step(y_of(e)).rudder_rate_rad_s
    assert sent != 0.0
    late = track_error(errors[4].stamp_ns + (missing + 1) * PERIOD_NS, yn=0.02, psin=-0.01, delta=0.03)
    d = loop.step(late, late.stamp_ns)
    for j in range(1, missing + 1):  # the actuator keeps the last command for 0.5 s: periods 1 and 2, not 3
        by_hand.predict(sent if j * 0.2 <= 0.5 else 0.0)
    expected = by_hand.step(y_of(late))
    assert d.kind is CommandKind.CONTROL and d.status is LoopStatus.ACTIVE and d.predicted_periods == missing
    np.testing.assert_allclose(d.x_hat, by_hand.x_hat, rtol=1e-12, atol=1e-15)
    assert d.rudder_rate_rad_s == pytest.approx(expected.rudder_rate_rad_s, rel=1e-12, abs=1e-15)
    c = loop.counters
    assert (c.gaps, c.predicted_periods, c.resets, c.steps) == (1, missing, 1, 6)


def test_the_prediction_differs_from_a_frozen_estimate_and_from_a_zero_command(design):
    """The gap's predictions are not a no-op, and they do use the command that was sent."""
    errors = random_errors(5, seed=21)
    late = track_error(errors[-1].stamp_ns + 3 * PERIOD_NS, yn=0.01)
    loop = ControlLoop(design)
    run(loop, errors)
    d = loop.step(late, late.stamp_ns)
    frozen, zero = LqgController(design), LqgController(design)
    for e in errors:
        frozen.step(y_of(e))
        zero.step(y_of(e))
    zero.predict(0.0)
    zero.predict(0.0)
    frozen.step(y_of(late))
    zero.step(y_of(late))
    assert not np.allclose(d.x_hat, frozen.x_hat)
    assert not np.allclose(d.x_hat, zero.x_hat)


def test_commands_older_than_the_actuator_timeout_count_as_zero(design):
    loop, by_hand = ControlLoop(design, actuator_timeout_s=0.25), LqgController(design)
    errors = random_errors(4, seed=5)
    run(loop, errors)
    for e in errors:
        sent = by_hand.step(y_of(e)).rudder_rate_rad_s
    late = track_error(errors[-1].stamp_ns + 3 * PERIOD_NS, yn=0.01)
    d = loop.step(late, late.stamp_ns)
    by_hand.predict(sent)  # 0.2 s after the command: still in force
    by_hand.predict(0.0)  # 0.4 s > 0.25 s: the actuator has timed out
    by_hand.step(y_of(late))
    np.testing.assert_allclose(d.x_hat, by_hand.x_hat, rtol=1e-12, atol=1e-15)


def test_after_a_hold_sent_by_a_watchdog_the_gap_is_predicted_with_zero(design):
    loop, by_hand = ControlLoop(design), LqgController(design)
    errors = random_errors(4, seed=6)
    run(loop, errors)
    for e in errors:
        by_hand.step(y_of(e))
    loop.sent_hold()
    late = track_error(errors[-1].stamp_ns + 2 * PERIOD_NS, yn=0.01)
    d = loop.step(late, late.stamp_ns)
    by_hand.predict(0.0)
    by_hand.step(y_of(late))
    np.testing.assert_allclose(d.x_hat, by_hand.x_hat, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("max_gap", [0, 1, 3])
def test_more_than_max_gap_periods_without_a_measurement_resets_the_estimator(design, max_gap):
    loop = ControlLoop(design, max_gap_periods=max_gap)
    errors = random_errors(5, seed=8)
    run(loop, errors)
    late = track_error(errors[-1].stamp_ns + (max_gap + 2) * PERIOD_NS, yn=0.03, psin=0.01)
    d = loop.step(late, late.stamp_ns)
    fresh = LqgController(design)
    expected = fresh.step(y_of(late))
    assert d.status is LoopStatus.RESET and d.kind is CommandKind.CONTROL and d.predicted_periods == 0
    np.testing.assert_array_equal(d.x_hat, fresh.x_hat)
    assert d.rudder_rate_rad_s == expected.rudder_rate_rad_s
    assert loop.last_reset_reason == f"no measurement for {max_gap + 1} periods"
    assert loop.counters.resets == 2  # at the start, and once for the gap (not again when tracking resumes)
    assert loop.counters.predicted_periods == 0 and loop.counters.gaps == 1


def test_a_gap_of_exactly_max_gap_periods_is_still_predicted(design):
    loop = ControlLoop(design, max_gap_periods=2)
    run(loop, random_errors(3, seed=9))
    d = loop.step(track_error(2 * PERIOD_NS + 3 * PERIOD_NS), 5 * PERIOD_NS)
    assert d.status is LoopStatus.ACTIVE and d.predicted_periods == 2


def test_a_lost_pacing_fix_shifts_the_phase_by_half_a_period_and_counts_as_one_missing_period(design):
    loop = ControlLoop(design)
    run(loop, random_errors(3, seed=2))  # stamps 0, 0.2, 0.4; the fix at 0.6 is lost, 0.7 paces
    d = loop.step(track_error(700_000_000, yn=0.01), 700_000_000)
    assert d.predicted_periods == 1 and loop.counters.gaps == 1


def test_stamps_a_little_off_the_period_round_to_whole_periods(design):
    loop = ControlLoop(design)
    run(loop, random_errors(2, seed=1))
    d = loop.step(track_error(PERIOD_NS + PERIOD_NS + 30_000_000), 0)  # 0.23 s after: no period missing
    assert d.predicted_periods == 0
    d = loop.step(track_error(PERIOD_NS * 2 + 30_000_000 + 2 * PERIOD_NS - 40_000_000), 0)  # 0.36 s: one missing
    assert d.predicted_periods == 1


# --- refused stamps -------------------------------------------------------


def test_duplicate_and_out_of_order_stamps_get_no_command_and_change_nothing(design):
    loop = ControlLoop(design)
    errors = random_errors(4, seed=4)
    run(loop, errors)
    x_before = loop.controller.x_hat.copy()
    assert loop.step(track_error(errors[-1].stamp_ns, yn=0.5), errors[-1].stamp_ns) is None
    assert loop.step(track_error(errors[1].stamp_ns, yn=0.5), errors[-1].stamp_ns) is None
    assert loop.step(track_error(errors[-1].stamp_ns - 1, yn=0.5), errors[-1].stamp_ns) is None
    c = loop.counters
    assert (c.duplicates, c.out_of_order, c.steps) == (1, 2, 4)
    np.testing.assert_array_equal(loop.controller.x_hat, x_before)
    assert loop.last_stamp_ns == errors[-1].stamp_ns
    d = loop.step(track_error(errors[-1].stamp_ns + PERIOD_NS), errors[-1].stamp_ns + PERIOD_NS)
    assert d is not None and d.predicted_periods == 0  # the refused ones did not count as periods either


# --- holds ------------------------------------------------------------------


@pytest.mark.parametrize("error, now_ns, reason", [
    (track_error(0, valid=False, invalid_reason="rudder angle stale: 0.100 s old at the fix (limit 0.05 s)"), 0,
     "track error invalid: rudder angle stale: 0.100 s old at the fix (limit 0.05 s)"),
    (track_error(0, valid=False), 0, "track error invalid: no fix, stale or non-finite sensors"),
    (track_error(0, yn=math.nan), 0, "track error has non-finite values"),
    (track_error(0, delta=math.inf), 0, "track error has non-finite values"),
    (track_error(0, yn=0.1), 2_000_000_000, "track error stale by 2.00 s"),
    (track_error(0, yn=0.1, normalization=2), 0, "track error normalization 2, the controller's model expects 1"),
], ids=["invalid-with-reason", "invalid", "nan", "inf", "stale", "normalization"])
def test_bad_track_errors_give_the_hold_with_the_reason(design, error, now_ns, reason):
    loop = ControlLoop(design)
    d = loop.step(error, now_ns)
    assert (d.kind, d.status, d.rudder_rate_rad_s, d.message) == (CommandKind.HOLD, LoopStatus.HOLD, 0.0, reason)
    assert d.y is None and d.x_hat is None
    assert loop.counters.holds == 1 and loop.counters.hold_reasons == {reason.split(":")[0]: 1}


def test_a_hold_never_freezes_the_estimate_it_is_predicted_with_the_hold(design):
    loop, by_hand = ControlLoop(design), LqgController(design)
    errors = random_errors(5, seed=12)
    run(loop, errors)
    for e in errors:
        by_hand.step(y_of(e))
    before = loop.controller.x_hat.copy()
    bad = track_error(errors[-1].stamp_ns + PERIOD_NS, valid=False, invalid_reason="GPS reports no fix")
    d = loop.step(bad, bad.stamp_ns)
    by_hand.predict(0.0)
    assert d.kind is CommandKind.HOLD and d.predicted_periods == 1
    assert not np.allclose(loop.controller.x_hat, before)  # it moved
    np.testing.assert_allclose(loop.controller.x_hat, by_hand.x_hat, rtol=1e-12, atol=1e-15)
    good = track_error(bad.stamp_ns + PERIOD_NS, yn=0.02)
    d = loop.step(good, good.stamp_ns)
    by_hand.step(y_of(good))
    assert d.status is LoopStatus.ACTIVE and d.predicted_periods == 0  # the hold's period was predicted already
    np.testing.assert_allclose(d.x_hat, by_hand.x_hat, rtol=1e-12, atol=1e-15)
    assert loop.counters.hold_reasons == {"track error invalid": 1}


def test_holds_count_as_periods_without_a_measurement_towards_the_reset(design):
    loop = ControlLoop(design, max_gap_periods=3)
    errors = random_errors(3, seed=13)
    run(loop, errors)
    t = errors[-1].stamp_ns
    for k in range(1, 4):
        assert loop.step(track_error(t + k * PERIOD_NS, valid=False), t + k * PERIOD_NS).kind is CommandKind.HOLD
    d = loop.step(track_error(t + 4 * PERIOD_NS, yn=0.01), t + 4 * PERIOD_NS)
    assert d.status is LoopStatus.ACTIVE  # three holds: still predicted
    t += 4 * PERIOD_NS
    kinds = [loop.step(track_error(t + k * PERIOD_NS, valid=False), t + k * PERIOD_NS).kind for k in range(1, 5)]
    assert kinds == [CommandKind.HOLD] * 3 + [CommandKind.SAFE]  # past the short gap: the rudder centred
    assert loop.last_reset_reason == "safe command: centre_rudder"
    d = loop.step(track_error(t + 5 * PERIOD_NS, yn=0.01), t + 5 * PERIOD_NS)
    assert d.status is LoopStatus.RESET
    fresh = LqgController(design)
    fresh.step(y_of(track_error(0, yn=0.01)))
    np.testing.assert_array_equal(d.x_hat, fresh.x_hat)


def test_a_hold_then_a_gap_is_predicted_with_zero(design):
    # the plain LQG's estimator (governor off): the governor moves the estimate by its reference
    loop, by_hand = ControlLoop(design, governor=GovernorSettings(enabled=False)), LqgController(design)
    errors = random_errors(4, seed=14)
    run(loop, errors)
    for e in errors:
        by_hand.step(y_of(e))
    t = errors[-1].stamp_ns
    loop.step(track_error(t + PERIOD_NS, valid=False), t + PERIOD_NS)
    d = loop.step(track_error(t + 3 * PERIOD_NS, yn=0.01), t + 3 * PERIOD_NS)
    for _ in range(2):  # the hold's own period, then the missing one: both at 0
        by_hand.predict(0.0)
    by_hand.step(y_of(track_error(0, yn=0.01)))
    assert d.predicted_periods == 1
    np.testing.assert_allclose(d.x_hat, by_hand.x_hat, rtol=1e-12, atol=1e-15)


@pytest.mark.filterwarnings("ignore:overflow encountered in matmul:RuntimeWarning")
def test_a_non_finite_estimate_is_a_hold_and_a_reset(design):
    loop = ControlLoop(design)
    run(loop, random_errors(2, seed=15))
    huge = dataclasses.replace(track_error(2 * PERIOD_NS), azimuth_error_normalized=1e308)  # finite, but overflows
    d = loop.step(huge, huge.stamp_ns)
    assert d.kind is CommandKind.HOLD and d.rudder_rate_rad_s == 0.0
    assert d.message == "controller produced a non-finite command; estimator reset"
    assert loop.last_reset_reason == "non-finite estimate" and np.all(loop.controller.x_hat == 0.0)
    d = loop.step(track_error(3 * PERIOD_NS, yn=0.01), 3 * PERIOD_NS)
    assert d.status is LoopStatus.RESET and np.all(np.isfinite(d.x_hat))


# --- turns and lines ------------------------------------------------------


def test_a_turn_is_open_loop_and_the_next_line_starts_from_a_reset_estimator(design):
    loop = ControlLoop(design, turn_rudder_angle_rad=math.radians(15.0))
    run(loop, random_errors(5, seed=16))
    t = 5 * PERIOD_NS
    d = loop.step(track_error(t, phase=Phase.TURNING, line_id=2, delta=0.05, turn_direction=1.0), t)
    expected = turn_rate_command(rudder_angle_rad=0.05, target_rad=math.radians(15.0), dt_s=0.2,
                                 limit_rad_s=design.rudder_rate_limit_rad_s)
    assert (d.kind, d.status, d.message) == (CommandKind.OPEN_LOOP, LoopStatus.ACTIVE, "open-loop turn")
    assert d.rudder_rate_rad_s == expected and d.saturated == (abs(expected) >= design.rudder_rate_limit_rad_s)
    assert loop.last_reset_reason == "turn" and not loop.active
    d = loop.step(track_error(t + PERIOD_NS, phase=Phase.TURNING, line_id=2, delta=0.26, turn_direction=-1.0), t + PERIOD_NS)
    assert d.rudder_rate_rad_s == -design.rudder_rate_limit_rad_s and d.saturated  # to starboard, at the limit
    first = track_error(t + 2 * PERIOD_NS, line_id=2, yn=0.04, psin=0.01, delta=0.1)
    d = loop.step(first, first.stamp_ns)
    fresh = LqgController(design)
    fresh.step(y_of(first))
    assert d.status is LoopStatus.RESET and d.message == "estimator reset for line 2"
    np.testing.assert_array_equal(d.x_hat, fresh.x_hat)
    assert loop.counters.turns == 2


def test_a_gap_during_a_turn_predicts_nothing(design):
    loop = ControlLoop(design)
    loop.step(track_error(0, phase=Phase.TURNING, line_id=2, turn_direction=1.0), 0)
    d = loop.step(track_error(3 * PERIOD_NS, phase=Phase.TURNING, line_id=2, turn_direction=1.0), 3 * PERIOD_NS)
    assert d.kind is CommandKind.OPEN_LOOP and d.predicted_periods == 0 and loop.counters.gaps == 1


def test_a_new_line_id_while_tracking_resets_the_estimator(design):
    loop = ControlLoop(design)
    run(loop, random_errors(4, seed=17))
    e = track_error(4 * PERIOD_NS, line_id=9, yn=0.02)
    d = loop.step(e, e.stamp_ns)
    fresh = LqgController(design)
    fresh.step(y_of(e))
    assert d.status is LoopStatus.RESET and d.message == "estimator reset for line 9"
    np.testing.assert_array_equal(d.x_hat, fresh.x_hat)


# --- the kinematic LQR, and construction ------------------------------------


def test_the_kinematic_lqr_has_no_estimator_to_predict():
    design = design_controller(discretize(normalized_kinematic_model()), cross_track_max=0.15,
                               rudder_rate_max_rad_s=RATE_MAX, kind=ControllerKind.KINEMATIC_LQR)
    loop = ControlLoop(design)
    loop.step(track_error(0, yn=0.1), 0)
    d = loop.step(track_error(3 * PERIOD_NS, yn=0.1, psin=0.02, delta=0.01), 3 * PERIOD_NS)
    y = np.array([0.1, 0.02, 0.01])
    raw = float(-(design.k @ y)[0])
    assert d.rudder_rate_rad_s == pytest.approx(float(np.clip(raw, -design.rudder_rate_limit_rad_s,
                                                                   design.rudder_rate_limit_rad_s)))
    assert d.predicted_periods == 2 and d.status is LoopStatus.ACTIVE


@pytest.mark.parametrize("kwargs, match", [
    ({"max_gap_periods": -1}, "max_gap_periods must be >= 0; found -1"),
    ({"cross_track_limit_m": 0.0}, "cross_track_limit_m must be positive; found 0.0"),
    ({"stale_after_s": math.nan}, "stale_after_s must be positive; found nan"),
    ({"actuator_timeout_s": -0.5}, "actuator_timeout_s must be positive; found -0.5"),
])
def test_the_loop_refuses_bad_settings(design, kwargs, match):
    with pytest.raises(ValueError, match=match):
        ControlLoop(design, **kwargs)


# --- built from the node's parameter values ---------------------------------

NODE_VALUES = {
    "cross_track_limit_m": 4.0, "turn_rudder_angle_deg": 12.0, "stale_after_s": 0.3, "max_gap_periods": 2,
    "actuator_timeout_s": 0.25, "on_fix_lost": "heading_hold", "dead_reckoning_max_s": 1.0, "heading_hold_max_s": 60.0,
    "heading_hold_lever_m": 2.0, "heading_hold_natural_frequency_rad_s": 0.8, "heading_hold_damping_ratio": 0.9,
    "heading_hold_rudder_angle_max_deg": 8.0, "heading_hold_rudder_time_constant_s": 0.5,
    "rudder_trim_time_constant_s": 10.0, "innovation_gate_cross_track_m": 1.5, "innovation_gate_azimuth_deg": 20.0,
    "innovation_gate_max_consecutive": 4, "governor_enabled": True, "governor_horizon_steps": 50,
    "governor_rudder_rate_fraction": 0.9, "governor_rudder_angle_max_deg": 12.0, "governor_azimuth_max_deg": 35.0,
    "controller_file": "not read here", "track_error_timeout_s": 0.4,  # the node's own: ignored by the loop
}
"""A full set of the lqg_controller node's loop parameters (ROS units: degrees), none of them a default."""


def by_keywords(design: ControllerDesign) -> ControlLoop:
    """The loop of NODE_VALUES, each keyword spelled out (radians, dataclasses)."""
    return ControlLoop(
        design, cross_track_limit_m=4.0, turn_rudder_angle_rad=math.radians(12.0), stale_after_s=0.3, max_gap_periods=2,
        actuator_timeout_s=0.25,
        failsafe=FailsafePolicy(on_fix_lost=FixLostAction.HEADING_HOLD, dead_reckoning_max_s=1.0, heading_hold_max_s=60.0),
        heading_hold=HeadingHoldSettings(lever_m=2.0, natural_frequency_rad_s=0.8, damping_ratio=0.9,
                                         rudder_angle_max_rad=math.radians(8.0), rudder_time_constant_s=0.5),
        innovation_gate=InnovationGate(cross_track_m=1.5, azimuth_rad=math.radians(20.0), max_consecutive=4),
        rudder_trim_time_constant_s=10.0,
        governor=GovernorSettings(horizon_steps=50, rudder_rate_fraction=0.9, rudder_angle_max_rad=math.radians(12.0),
                                  azimuth_max_rad=math.radians(35.0)))


def same(a: ControlDecision | None, b: ControlDecision | None) -> bool:
    """Two decisions field by field (arrays element by element, exactly)."""
    if a is None or b is None:
        return a is b
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))


def test_from_parameters_is_the_loop_the_keywords_build(design):
    built, by_hand = ControlLoop.from_parameters(design, NODE_VALUES), by_keywords(design)
    for name in ("cross_track_limit_m", "turn_rudder_angle_rad", "stale_after_ns", "max_gap_periods", "actuator_timeout_s",
                 "policy", "gate", "trim_alpha"):
        assert getattr(built, name) == getattr(by_hand, name), name
    assert built.governor is not None and by_hand.governor is not None
    assert built.governor.settings == by_hand.governor.settings != GovernorSettings()
    assert built.heading_hold == by_hand.heading_hold and built.heading_hold.lever_m == 2.0
    errors = random_errors(40, seed=3)
    errors[20] = track_error(errors[20].stamp_ns, yn=0.5, psin=0.3)  # a far one: clipped, gated
    assert all(same(a, b) for a, b in zip(run(built, errors), run(by_hand, errors), strict=True))


def test_from_parameters_names_a_missing_parameter(design):
    values = {k: v for k, v in NODE_VALUES.items() if k != "stale_after_s"}
    with pytest.raises(ValueError, match="the controller's parameters have no stale_after_s; it has "):
        ControlLoop.from_parameters(design, values)
    with pytest.raises(ValueError, match="have no heading_hold_damping_ratio"):
        ControlLoop.from_parameters(design, {k: v for k, v in NODE_VALUES.items() if k != "heading_hold_damping_ratio"})


@pytest.mark.parametrize("change, match", [
    ({"heading_hold_max_s": 0.5}, "parameters on_fix_lost, dead_reckoning_max_s, heading_hold_max_s: heading_hold_max_s "
                                  r"\(since the fix was lost\) must be >= dead_reckoning_max_s"),
    ({"on_fix_lost": "pray"}, "parameters on_fix_lost, .*: on_fix_lost must be one of"),
    ({"max_gap_periods": 2.5}, "max_gap_periods must be an integer; found 2.5"),
    ({"rudder_trim_time_constant_s": 0.0}, "rudder_trim_time_constant_s must be positive; found 0.0"),
    ({"turn_rudder_angle_deg": math.inf}, "turn_rudder_angle_rad must be finite; found inf"),
    ({"governor_horizon_steps": 1}, "governor horizon_steps must be an integer >= 2; found 1"),
    ({"governor_rudder_rate_fraction": 1.5}, r"governor rudder_rate_fraction must be in \(0, 1\]; found 1.5"),
])
def test_live_settings_are_refused_as_at_start(design, change, match):
    values = {**NODE_VALUES, **change}
    with pytest.raises(ValueError, match=match):
        LoopSettings.from_parameters(values)
    with pytest.raises(ValueError, match=match):
        ControlLoop.from_parameters(design, values)


def test_configure_changes_the_next_step_and_keeps_the_estimate_and_the_counters(design):
    errors = random_errors(20, seed=4)
    far = track_error(20 * PERIOD_NS, yn=0.6)  # 3.75 m: beyond a 2 m limit, within the 4 m one
    clip = {**NODE_VALUES, "governor_enabled": False}  # the clip's limit (with the governor it is not used)
    loop, reference = ControlLoop.from_parameters(design, clip), ControlLoop.from_parameters(design, clip)
    run(loop, errors), run(reference, errors)
    loop.configure(LoopSettings.from_parameters({**clip, "cross_track_limit_m": 2.0}))
    assert loop.counters == reference.counters and np.array_equal(loop.controller.x_hat, reference.controller.x_hat)
    narrowed = ControlLoop.from_parameters(design, clip)
    narrowed.cross_track_limit_m = 2.0
    run(narrowed, errors)
    d, d_reference, d_narrowed = (lp.step(far, far.stamp_ns) for lp in (loop, reference, narrowed))
    assert same(d, d_narrowed) and not same(d, d_reference)
