"""Failsafes of the controller's core, without ROS: the stages, the heading hold, the innovation gate.

The loop runs on a model identified from a simulated pilot pass (as the
boat's is made); the closed-loop tests run it against the plant core through
a simulated GPS loss (failsafe_sim: the guidance core that flies, the
bridge's centring).
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from atlantis_gnc.core.common import DesignError
from atlantis_gnc.core.control import (
    ControllerDesign,
    LqgController,
    design_controller,
    discretize,
    kinematic_model,
    measurement,
)
from atlantis_gnc.core.control.control_loop import CommandKind, ControlInput, ControlLoop, LoopStatus, PositionSource
from atlantis_gnc.core.control.governor import GovernorSettings
from atlantis_gnc.core.failsafe import InnovationGate
from atlantis_gnc.core.failsafe.failsafe import Failsafe, FailsafePolicy, FixLostAction, WingMode, wing_mode
from atlantis_gnc.core.failsafe.heading_hold import HeadingHold, yaw_lever_from_model
from atlantis_gnc.core.identification import identify
from atlantis_gnc.core.model import Normalization, StateSpaceModel
from atlantis_gnc.core.navigation import Phase
from atlantis_sim.core.plant import CatamaranPlant, PlantParameters
from harness.failsafe_sim import east_line, run_gps_loss
from harness.gnc_systems import boat_model, pilot_records

PERIOD_NS = 200_000_000
RATE_MAX = math.radians(25.0)
SPEED = 2.5


@pytest.fixture(scope="module")
def identified_model() -> StateSpaceModel:
    records = pilot_records(speeds_mps=(2.5,), passes_per_speed=1, length_m=150.0, seed=1)
    return identify(records, p=20, order=4, normalization=Normalization.EXACT, refine_gain=False).model


@pytest.fixture(scope="module")
def design(identified_model) -> ControllerDesign:
    return design_controller(identified_model, cross_track_max=0.15, rudder_rate_max_rad_s=RATE_MAX)


def error(k: int, *, y_m: float = 0.0, psi: float = 0.0, delta: float = 0.0, source: int = PositionSource.GPS,
          fix_lost_s: float = 0.0, yaw_rate: float = 0.0, **extra) -> ControlInput:
    """The track error of step k (stamp k periods), physical values normalized EXACT at 2.5 m/s."""
    fields = dict(stamp_ns=k * PERIOD_NS, valid=True, phase=Phase.TRACKING, line_id=1, normalization=1,
                  cross_track_m=y_m, azimuth_error_rad=psi, rudder_angle_rad=delta,
                  cross_track_normalized=y_m / SPEED**2, azimuth_error_normalized=psi / SPEED,
                  position_source=source, fix_lost_s=fix_lost_s, yaw_rate_rad_s=yaw_rate, speed_mps=SPEED,
                  normalization_speed_mps=SPEED)
    fields.update(extra)
    return ControlInput(**fields)


def y_of(e: ControlInput) -> np.ndarray:
    return measurement(e, normalized=True, cross_track_limit_m=5.0)


def tracking(count: int, seed: int = 1) -> list[ControlInput]:
    rng = np.random.default_rng(seed)
    return [error(k, y_m=float(rng.normal(0, 0.2)), psi=float(rng.normal(0, 0.02)), delta=float(rng.normal(0, 0.02)))
            for k in range(count)]


# --- the policy ---------------------------------------------------------------


@pytest.mark.parametrize("action, fix_lost_s, stage", [
    (FixLostAction.DEAD_RECKON, 0.0, Failsafe.DEAD_RECKONING),
    (FixLostAction.DEAD_RECKON, 30.0, Failsafe.DEAD_RECKONING),
    (FixLostAction.DEAD_RECKON, 30.2, Failsafe.HEADING_HOLD),
    (FixLostAction.DEAD_RECKON, 120.0, Failsafe.HEADING_HOLD),
    (FixLostAction.DEAD_RECKON, 120.2, Failsafe.CENTRE_RUDDER),
    (FixLostAction.HEADING_HOLD, 0.2, Failsafe.HEADING_HOLD),
    (FixLostAction.HEADING_HOLD, 120.2, Failsafe.CENTRE_RUDDER),
    (FixLostAction.CENTRE, 0.2, Failsafe.CENTRE_RUDDER),
    (FixLostAction.DEAD_RECKON, math.nan, Failsafe.CENTRE_RUDDER),
    (FixLostAction.DEAD_RECKON, -1.0, Failsafe.CENTRE_RUDDER),
])
def test_the_stage_follows_the_time_since_the_fix(action, fix_lost_s, stage):
    policy = FailsafePolicy(on_fix_lost=action, dead_reckoning_max_s=30.0, heading_hold_max_s=120.0)
    assert policy.fix_lost_stage(fix_lost_s) is stage


def test_the_default_chain_and_the_wing():
    policy = FailsafePolicy()
    assert (policy.on_fix_lost, policy.dead_reckoning_max_s, policy.heading_hold_max_s) == (FixLostAction.DEAD_RECKON, 2.0, 120.0)
    assert FailsafePolicy(on_fix_lost="heading_hold").on_fix_lost is FixLostAction.HEADING_HOLD
    assert [wing_mode(f) for f in Failsafe] == [WingMode.TRIM, WingMode.TRIM, WingMode.TRIM, WingMode.FEATHER, WingMode.FEATHER]


@pytest.mark.parametrize("kwargs, match", [
    ({"on_fix_lost": "loiter"}, "on_fix_lost must be one of dead_reckon | heading_hold | centre; found 'loiter'"),
    ({"dead_reckoning_max_s": -1.0}, "dead_reckoning_max_s must be a finite number of seconds >= 0; found -1.0"),
    ({"heading_hold_max_s": math.inf}, "heading_hold_max_s must be a finite number of seconds >= 0; found inf"),
    ({"dead_reckoning_max_s": 50.0, "heading_hold_max_s": 40.0}, "heading_hold_max_s .* must be >= dead_reckoning_max_s"),
])
def test_a_bad_policy_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FailsafePolicy(**kwargs)


# --- the heading hold ---------------------------------------------------------


def test_the_yaw_lever_comes_from_the_model(identified_model):
    paper = boat_model(damping=0.0).replace(normalization=Normalization.EXACT)
    assert yaw_lever_from_model(paper) == pytest.approx(3.62, rel=0.03)  # the yaw lag biases it a little
    physical = discretize(kinematic_model(speed_mps=2.0, lever_m=5.0))
    assert yaw_lever_from_model(physical) == pytest.approx(5.0, rel=0.03)
    assert yaw_lever_from_model(identified_model) == pytest.approx(3.62, rel=0.1)  # the plant's 3.62 m, identified


def test_a_model_without_a_yaw_response_gives_no_heading_hold():
    m = boat_model().replace(normalization=Normalization.EXACT)
    deaf = m.replace(a=np.diag([0.5, 0.5, 0.5, 1.0]))  # the rudder drives nothing
    with pytest.raises(DesignError, match="gives a lever of .* expected 0.3-50 m"):
        yaw_lever_from_model(deaf)
    with pytest.raises(DesignError, match="needs provenance speed_mps"):
        yaw_lever_from_model(m.replace(normalization=Normalization.NONE, provenance={}))


def test_the_heading_hold_places_its_poles_and_turns_back_to_the_course():
    hold = HeadingHold(lever_m=3.62, natural_frequency_rad_s=1.0, damping_ratio=0.7, rudder_time_constant_s=0.4,
                       rudder_rate_limit_rad_s=RATE_MAX)
    kp, kd = hold.gains(2.0)
    assert (kp, kd) == pytest.approx((3.62 / 2.0, 2 * 0.7 * 3.62 / 2.0))
    assert hold.gains(0.2) == hold.gains(1.0)  # the speed floor
    left, _ = hold.rudder_rate(azimuth_error_rad=math.radians(3), yaw_rate_rad_s=0.0, rudder_angle_rad=0.0, speed_mps=2.0)
    turning, _ = hold.rudder_rate(azimuth_error_rad=0.0, yaw_rate_rad_s=0.02, rudder_angle_rad=0.0, speed_mps=2.0)
    assert left < 0 and turning < 0  # heading left of the course, or turning left: rudder to starboard
    expected = (-kp * math.radians(3)) / 0.4
    assert left == pytest.approx(expected)
    trimmed, _ = hold.rudder_rate(azimuth_error_rad=0.0, yaw_rate_rad_s=0.0, rudder_angle_rad=0.0, speed_mps=2.0,
                                  rudder_trim_rad=0.01)
    assert trimmed == pytest.approx(0.01 / 0.4)
    rate, saturated = hold.rudder_rate(azimuth_error_rad=1.0, yaw_rate_rad_s=0.0, rudder_angle_rad=0.2, speed_mps=2.0)
    assert rate == -RATE_MAX and saturated  # asks for -10 deg from +11.5 deg: at the rate limit
    assert hold.rudder_rate(azimuth_error_rad=math.nan, yaw_rate_rad_s=0.0, rudder_angle_rad=0.0, speed_mps=2.0) == (0.0, False)
    with pytest.raises(DesignError, match="heading hold damping_ratio must be a positive number; found -1"):
        HeadingHold(lever_m=3.62, damping_ratio=-1)


# --- the stages in the loop ---------------------------------------------------


def test_dead_reckoning_keeps_the_estimator_running_then_heading_hold_then_centre(design):
    loop = ControlLoop(design, failsafe=FailsafePolicy(dead_reckoning_max_s=0.5, heading_hold_max_s=1.0))
    by_hand = LqgController(design)
    errors = tracking(10)
    for e in errors:
        loop.step(e, e.stamp_ns)
        by_hand.step(y_of(e))
    dr = error(10, y_m=0.3, psi=0.01, delta=0.02, source=PositionSource.DEAD_RECKONING, fix_lost_s=0.4)
    d = loop.step(dr, dr.stamp_ns)
    expected = by_hand.step(y_of(dr))
    assert (d.kind, d.status, d.failsafe, d.wing) == (CommandKind.CONTROL, LoopStatus.ACTIVE, Failsafe.DEAD_RECKONING, WingMode.TRIM)
    assert d.failsafe_reason == "fix lost 0.4 s: LQG on the dead-reckoned cross-track (up to 0.5 s)"
    assert d.rudder_rate_rad_s == expected.rudder_rate_rad_s
    np.testing.assert_array_equal(d.x_hat, by_hand.x_hat)
    hh = error(11, psi=math.radians(4), delta=0.0, source=PositionSource.DEAD_RECKONING, fix_lost_s=0.6, yaw_rate=0.01)
    d = loop.step(hh, hh.stamp_ns)
    trim = loop.rudder_trim_rad
    assert trim is not None and abs(trim) < 0.05
    rate, _ = loop.heading_hold.rudder_rate(azimuth_error_rad=hh.azimuth_error_rad, yaw_rate_rad_s=0.01,
                                            rudder_angle_rad=0.0, speed_mps=SPEED, rudder_trim_rad=trim)
    assert (d.kind, d.failsafe, d.message, d.wing) == (CommandKind.CONTROL, Failsafe.HEADING_HOLD, "heading hold", WingMode.TRIM)
    assert d.rudder_rate_rad_s == rate and rate < 0
    assert loop.last_reset_reason == "heading hold" and not loop.active
    centre = error(12, source=PositionSource.DEAD_RECKONING, fix_lost_s=1.2)
    d = loop.step(centre, centre.stamp_ns)
    assert (d.kind, d.status, d.failsafe, d.wing, d.rudder_rate_rad_s) == (
        CommandKind.SAFE, LoopStatus.HOLD, Failsafe.CENTRE_RUDDER, WingMode.FEATHER, 0.0)
    assert d.failsafe_reason == "fix lost 1.2 s: rudder centred, wing feathered"
    back = error(13, y_m=0.5)
    d = loop.step(back, back.stamp_ns)
    assert (d.kind, d.status, d.failsafe, d.wing) == (CommandKind.CONTROL, LoopStatus.RESET, Failsafe.NONE, WingMode.TRIM)
    c = loop.counters
    assert (c.dead_reckoning_steps, c.heading_hold_steps, c.safe) == (1, 1, 1)


def test_a_fix_back_after_dead_reckoning_keeps_the_estimate_when_it_agrees(design):
    loop, by_hand = ControlLoop(design), LqgController(design)
    for e in tracking(10):
        loop.step(e, e.stamp_ns)
        by_hand.step(y_of(e))
    for k in range(10, 15):
        e = error(k, y_m=0.1, source=PositionSource.DEAD_RECKONING, fix_lost_s=(k - 9) * 0.2)
        loop.step(e, e.stamp_ns)
        by_hand.step(y_of(e))
    back = error(15, y_m=0.15)
    d = loop.step(back, back.stamp_ns)
    by_hand.step(y_of(back))
    assert (d.status, d.failsafe, d.message) == (LoopStatus.ACTIVE, Failsafe.NONE, "")
    np.testing.assert_array_equal(d.x_hat, by_hand.x_hat)


def test_a_fix_back_far_from_the_dead_reckoning_resets_the_estimator_onto_the_fix(design):
    loop = ControlLoop(design)
    for e in tracking(10):
        loop.step(e, e.stamp_ns)
    for k in range(10, 15):
        e = error(k, y_m=0.1, source=PositionSource.DEAD_RECKONING, fix_lost_s=(k - 9) * 0.2)
        loop.step(e, e.stamp_ns)
    back = error(15, y_m=4.0)  # the dead reckoning drifted 4 m
    d = loop.step(back, back.stamp_ns)
    fresh = LqgController(design)
    fresh.step(y_of(back))
    assert d.status is LoopStatus.RESET and d.message.startswith("fix back: innovation gated: cross-track +")
    assert d.message.endswith("estimator reset onto the fix")
    np.testing.assert_array_equal(d.x_hat, fresh.x_hat)
    assert loop.counters.gate_resets == 1 and loop.counters.gated == 0


def test_on_fix_lost_centre_centres_at_once(design):
    loop = ControlLoop(design, failsafe=FailsafePolicy(on_fix_lost=FixLostAction.CENTRE))
    loop.step(error(0), 0)
    d = loop.step(error(1, source=PositionSource.DEAD_RECKONING, fix_lost_s=0.2), PERIOD_NS)
    assert (d.kind, d.failsafe, d.wing) == (CommandKind.SAFE, Failsafe.CENTRE_RUDDER, WingMode.FEATHER)


def test_mission_end_centres_the_rudder_and_feathers_the_wing(design):
    loop = ControlLoop(design)
    for e in tracking(5):
        loop.step(e, e.stamp_ns)
    d = loop.step(error(5, phase=Phase.DONE), 5 * PERIOD_NS)
    assert (d.kind, d.status, d.failsafe, d.wing, d.rudder_rate_rad_s) == (
        CommandKind.SAFE, LoopStatus.HOLD, Failsafe.MISSION_END, WingMode.FEATHER, 0.0)
    assert d.message == d.failsafe_reason == "mission done or none given: rudder centred, wing feathered"
    assert not loop.active and loop.counters.safe == 1


@pytest.mark.parametrize("max_gap", [0, 2])
def test_invalid_track_errors_hold_for_a_short_gap_then_centre(design, max_gap):
    loop = ControlLoop(design, max_gap_periods=max_gap)
    for e in tracking(5):
        loop.step(e, e.stamp_ns)
    decisions = [loop.step(error(k, valid=False, invalid_reason="GPS reports no fix"), k * PERIOD_NS) for k in range(5, 9)]
    kinds = [d.kind for d in decisions]
    assert kinds == [CommandKind.HOLD] * max_gap + [CommandKind.SAFE] * (4 - max_gap)
    assert all(d.wing is WingMode.TRIM and d.failsafe is Failsafe.NONE for d in decisions[:max_gap])
    safe = decisions[max_gap]
    assert (safe.failsafe, safe.wing) == (Failsafe.CENTRE_RUDDER, WingMode.FEATHER)
    assert safe.message == (f"track error invalid: GPS reports no fix ({max_gap + 1} periods without a usable track error): "
                            "rudder centred, wing feathered")
    d = loop.step(error(9, y_m=0.1), 9 * PERIOD_NS)
    assert (d.kind, d.status, d.wing) == (CommandKind.CONTROL, LoopStatus.RESET, WingMode.TRIM)


def test_a_gap_of_missing_track_errors_counts_towards_the_centring(design):
    loop = ControlLoop(design, max_gap_periods=3)
    loop.step(error(0), 0)
    d = loop.step(error(4, valid=False), 4 * PERIOD_NS)  # three missing, then an invalid one: four periods
    assert d.kind is CommandKind.SAFE


def test_the_deadline_is_the_safe_command_and_resets_the_estimator(design):
    loop = ControlLoop(design)
    for e in tracking(5):
        loop.step(e, e.stamp_ns)
    d = loop.deadline(5 * PERIOD_NS, since_ns=4 * PERIOD_NS - 100_000_000)
    assert (d.kind, d.failsafe, d.wing, d.stamp_ns) == (CommandKind.SAFE, Failsafe.CENTRE_RUDDER, WingMode.FEATHER, 5 * PERIOD_NS)
    assert d.message == "no track error for 0.30 s: rudder centred, wing feathered"
    assert not loop.active
    d = loop.step(error(6, y_m=0.1), 6 * PERIOD_NS)
    assert d.status is LoopStatus.RESET


def test_non_finite_dead_reckoning_fields_are_an_invalid_track_error(design):
    loop = ControlLoop(design)
    d = loop.step(error(0, source=PositionSource.DEAD_RECKONING, fix_lost_s=math.nan), 0)
    assert d.kind is CommandKind.HOLD and d.message == "dead-reckoned track error has non-finite fix_lost_s, yaw rate or speed"
    d = loop.step(error(1, source=7), PERIOD_NS)
    assert d.kind is CommandKind.HOLD and d.message == "track error has unknown position source 7"


# --- the innovation gate --------------------------------------------------------


def converged(design, **kwargs) -> tuple[ControlLoop, LqgController]:
    loop, by_hand = ControlLoop(design, **kwargs), LqgController(design)
    for e in tracking(12):
        loop.step(e, e.stamp_ns)
        by_hand.step(y_of(e))
    assert loop.gate_ready_steps >= loop.gate.max_consecutive and loop.counters.gated == 0
    return loop, by_hand


def test_an_outlier_is_gated_the_other_outputs_still_update(design):
    loop, by_hand = converged(design)
    outlier = error(12, y_m=50.0, psi=0.01, delta=0.01)
    prior = by_hand.x_hat.copy()
    d = loop.step(outlier, outlier.stamp_ns)
    y = measurement(outlier, normalized=True)  # not clipped: the governor's loop takes the true measurement
    predicted_y = y.copy()
    trial = LqgController(design)
    trial.x_hat = prior.copy()
    predicted_y[0] -= trial.step(y, hold=True).innovation[0]
    expected = by_hand.step(predicted_y, hold=True)
    assert d.gated and d.kind is CommandKind.CONTROL and d.status is LoopStatus.ACTIVE
    assert d.message.startswith("innovation gated: cross-track +") and d.message.endswith("predicted (1 in a row, 1 in all)")
    assert "(bound 2 m)" in d.message
    assert d.rudder_rate_rad_s == expected.rudder_rate_rad_s
    np.testing.assert_allclose(d.x_hat, by_hand.x_hat, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(d.y, y)  # the state reports what was measured
    assert d.innovation[0] * SPEED**2 > 2.0
    good = error(13, y_m=0.1)
    d = loop.step(good, good.stamp_ns)
    assert not d.gated and d.message == "" and loop.counters.gated == 1


def test_the_gate_resets_onto_a_change_that_persists(design):
    loop, _ = converged(design, innovation_gate=InnovationGate(max_consecutive=3))
    decisions = [loop.step(error(k, y_m=4.0), k * PERIOD_NS) for k in range(12, 16)]
    assert [d.gated for d in decisions] == [True, True, True, False]
    last = decisions[-1]
    assert last.status is LoopStatus.RESET and last.message.endswith("3 steps in a row, taken as a real change; estimator reset")
    fresh = LqgController(design)
    fresh.step(y_of(error(15, y_m=4.0)))
    np.testing.assert_array_equal(last.x_hat, fresh.x_hat)
    assert (loop.counters.gated, loop.counters.gate_resets) == (4, 1)
    assert not loop.step(error(16, y_m=4.0), 16 * PERIOD_NS).gated  # not armed again until it has converged


def test_the_gate_is_not_armed_after_a_reset_nor_during_an_intercept(design):
    loop = ControlLoop(design, governor=GovernorSettings(enabled=False))  # the clip's intercept
    far = [loop.step(error(k, y_m=30.0 - k), k * PERIOD_NS) for k in range(10)]  # clipped to 5 m: an intercept
    assert not any(d.gated for d in far) and loop.gate_ready_steps == 0
    fresh = ControlLoop(design)
    d = fresh.step(error(0, y_m=4.0), 0)
    assert not d.gated  # the first measurement after a reset is never gated
    assert not ControlLoop(design, innovation_gate=InnovationGate(max_consecutive=0)).gate.enabled


def test_the_gate_converts_the_innovation_to_metres_and_radians():
    gate = InnovationGate(cross_track_m=2.0, azimuth_rad=0.5)
    r = gate.check(np.array([0.5, 0.1, 0.0]), normalization=Normalization.EXACT, speed_mps=2.0)
    assert (r.cross_track_m, r.azimuth_rad, r.cross_track_refused, r.azimuth_refused) == (2.0, 0.2, False, False)
    r = gate.check(np.array([0.6, 0.3, 0.0]), normalization=Normalization.PAPER, speed_mps=2.0)
    assert (r.cross_track_m, r.azimuth_rad, r.cross_track_refused, r.azimuth_refused) == (1.2, 0.6, False, True)
    assert gate.check(np.array([math.nan, 0.0, 0.0]), normalization=Normalization.NONE, speed_mps=1.0).refused
    with pytest.raises(ValueError, match="innovation gate cross_track_m must be positive; found 0"):
        InnovationGate(cross_track_m=0)
    with pytest.raises(ValueError, match="max_consecutive must be an integer >= 0; found 1.5"):
        InnovationGate(max_consecutive=1.5)


# --- closed loop: a 60 s GPS loss, a 50 m outlier ----------------------------------


def plant(speed_mps: float, seed: int, **extra) -> CatamaranPlant:
    """The trolling-motor plant without its side force (a model without current: no drift a dead reckoning cannot see)."""
    return CatamaranPlant(PlantParameters(cruise_speed_mps=speed_mps, seed=seed, motor_sway_per_speed=0.0, **extra))


@pytest.mark.parametrize("speed_mps", [1.5, 2.5, 3.5])
def test_a_60_s_gps_loss_on_the_default_chain_keeps_heading_and_drift_within_the_targets(design, speed_mps):
    """2 s on the LQG and the dead reckoning, then the heading hold: heading within 5 deg, drift under 5 m."""
    for seed in (1, 2):
        loop = ControlLoop(design)
        run = run_gps_loss(loop, plant(speed_mps, seed), line=east_line(), loss_start_s=40.0, loss_s=60.0, after_s=30.0)
        lost = run.during_loss()
        stages = [d.failsafe for d, x in zip(run.decisions, lost, strict=True) if x]
        assert stages[:10] == [Failsafe.DEAD_RECKONING] * 10 and set(stages[10:]) == {Failsafe.HEADING_HOLD}
        assert run.heading_error_max_deg < 5.0, (speed_mps, seed)
        assert run.cross_track_drift_m < 5.0, (speed_mps, seed)
        after = run.time_s >= run.loss_end_s + 10.0
        assert np.max(np.abs(run.true_cross_track_m[after])) < 2.0  # back on the line on GPS
        assert all(d.failsafe is Failsafe.NONE for d, a in zip(run.decisions, after, strict=True) if a)


@pytest.mark.parametrize("speed_mps", [1.5, 2.5, 3.5])
def test_a_60_s_gps_loss_on_the_lqg_alone_drifts_least_and_swings_the_heading_as_on_gps(design, speed_mps):
    """The alternative (dead_reckoning_max_s 61): the LQG on the dead reckoning all through, its estimator kept."""
    for seed in (1, 2):
        loop = ControlLoop(design, failsafe=FailsafePolicy(dead_reckoning_max_s=61.0))
        run = run_gps_loss(loop, plant(speed_mps, seed), line=east_line(), loss_start_s=40.0, loss_s=60.0, after_s=10.0)
        lost = run.during_loss()
        assert {d.failsafe for d, x in zip(run.decisions, lost, strict=True) if x} == {Failsafe.DEAD_RECKONING}
        assert run.cross_track_drift_m < 1.0, (speed_mps, seed)
        heading = np.degrees(np.abs(run.true_heading_error_rad))
        # the LQG's own wave-driven swings: up to 7.4 deg on GPS in these runs, RMS 1.5-3.6 deg
        assert heading[lost].max() < 7.5 and math.sqrt(np.mean(heading[lost] ** 2)) < 3.0, (speed_mps, seed)
        assert loop.counters.resets == 1  # the estimator ran through the loss and the fix's return


@pytest.mark.parametrize("speed_mps", [1.5, 2.5, 3.5])
def test_a_single_50_m_outlier_moves_the_rudder_by_less_than_a_degree(design, speed_mps):
    for seed in (1, 2):
        runs = [run_gps_loss(ControlLoop(design), plant(speed_mps, seed), line=east_line(), loss_start_s=60.0,
                             loss_s=0.0, after_s=0.0, outlier_at_s=outlier) for outlier in (None, 40.0)]
        gated = [sum(d.gated for d in r.decisions) for r in runs]
        assert gated == [0, 1]
        moved_deg = math.degrees(float(np.max(np.abs(runs[1].rudder_angle_rad - runs[0].rudder_angle_rad))))
        assert 0.0 < moved_deg < 1.0, (speed_mps, seed, moved_deg)
    ungated = [run_gps_loss(ControlLoop(design, innovation_gate=InnovationGate(max_consecutive=0)), plant(speed_mps, 1),
                            line=east_line(), loss_start_s=60.0, loss_s=0.0, after_s=0.0, outlier_at_s=outlier)
               for outlier in (None, 40.0)]
    assert math.degrees(float(np.max(np.abs(ungated[1].rudder_angle_rad - ungated[0].rudder_angle_rad)))) > 3.0


def test_the_loss_runs_through_the_guidance_core_at_the_simulators_rates_too(design):
    """100 Hz sensors and a 10 Hz GPS (the simulator's streams): the same stages, from guidance's own dead reckoning."""
    run = run_gps_loss(ControlLoop(design), plant(2.5, 1), line=east_line(), loss_start_s=20.0, loss_s=4.0, after_s=2.0,
                       sensor_period_s=0.01)
    lost = run.during_loss()
    stages = [d.failsafe for d, x in zip(run.decisions, lost, strict=True) if x]
    assert stages == [Failsafe.DEAD_RECKONING] * 10 + [Failsafe.HEADING_HOLD] * 10
    assert run.cross_track_drift_m < 1.0 and len(run.decisions) == 130
    with pytest.raises(ValueError, match="sensor_period_s must be a multiple of the plant step 0.01 s and divide or be a "
                                         "multiple of the GPS period 0.1 s; found 0.03"):
        run_gps_loss(ControlLoop(design), plant(2.5, 1), line=east_line(), loss_start_s=1.0, loss_s=1.0, after_s=1.0,
                     sensor_period_s=0.03)


def test_the_loop_refuses_a_bad_trim_time_constant(design):
    with pytest.raises(ValueError, match="rudder_trim_time_constant_s must be positive; found 0.0"):
        ControlLoop(design, rudder_trim_time_constant_s=0.0)


def test_a_dataclass_replace_keeps_the_position_source_an_int():
    e = dataclasses.replace(error(0), position_source=PositionSource.DEAD_RECKONING)
    assert int(e.position_source) == 1


def test_the_failsafe_cores_do_not_import_rclpy():
    code = ("import sys, atlantis_gnc.core.failsafe.failsafe, atlantis_gnc.core.failsafe.heading_hold, atlantis_gnc.core.failsafe.innovation_gate, "
            "atlantis_gnc.core.control.control_loop; print([m for m in sys.modules if m.startswith('rclpy') or m.endswith('_msgs')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
