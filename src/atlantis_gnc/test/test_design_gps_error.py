"""The GPS-error state: a Gauss-Markov offset on the cross-track output only, observable because
the azimuth (the GPS velocity's course) does not carry it; the controller regulates the boat's estimated position,
not the fix; the controller file keeps it; on a linear boat with a slow GPS error the estimate of the boat's
position is closer to the truth than the fix is."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from atlantis_gnc.core.common import DesignError, ModelFileError
from atlantis_gnc.core.control import (
    ControllerDesign,
    EstimatorForm,
    LqgController,
    design_controller,
    load_controller,
    save_controller,
)
from atlantis_gnc.core.control.disturbance import (
    Augmentation,
    Disturbance,
    DisturbanceSpec,
    augment,
    augmented_matrices,
    disturbance_directions,
    extend_augmentation,
    gauss_markov_decay,
)
from atlantis_gnc.core.design import (
    DesignConfigError,
    ObserverNoise,
    PerturbationSet,
    RobustnessCriteria,
    load_design_config,
    robustness,
    with_kalman_observer,
)
from atlantis_gnc.core.model import Normalization, StateSpaceModel
from atlantis_gnc.tools.design import default_disturbances, normalized_cross_track_max

LEVER_M = 3.62
DT = 0.2
V = 2.0
RATE = math.radians(25.0)
SHIPPED = Path(__file__).resolve().parents[3] / "params" / "design" / "design.yaml"


def physical_model() -> StateSpaceModel:
    """The normalized kinematic boat with a 0.6 s yaw lag, states [delta, r/V, psi/V, Y/V^2], ZOH at 0.2 s
    (as test_design_robust's), with a stabilizing G for the file's checks."""
    lag_s = 0.6
    a_c = np.array([[0, 0, 0, 0], [1 / (LEVER_M * lag_s), -1 / lag_s, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], float)
    b_c = np.array([[1.0], [0], [0], [0]])
    block = scipy.linalg.expm(np.block([[a_c, b_c], [np.zeros((1, 5))]]) * DT)
    a, b = block[:4, :4], block[:4, 4:]
    c = np.array([[0, 0, 0, 1], [0, 0, 1, 0], [1, 0, 0, 0]], float)
    r = np.diag([1e-2, 1e-3, 1e-5])
    p = scipy.linalg.solve_discrete_are(a.T, c.T, b @ b.T + 1e-6 * np.eye(4), r)
    g = -a @ p @ c.T @ np.linalg.inv(c @ p @ c.T + r)
    return StateSpaceModel(a=a, b=b, c=c, d=np.zeros((3, 1)), dt_s=DT, g=g, normalization=Normalization.EXACT)


def _design(y_max_m: float = 0.1) -> ControllerDesign:
    """The LQR of y_max with the tool's trim state (its observer rows left to the Kalman design: this model's G,
    a stand-in, does not carry them)."""
    model = physical_model()
    design = design_controller(model, cross_track_max=normalized_cross_track_max(y_max_m, V, model.normalization),
                               rudder_rate_max_rad_s=RATE, rudder_angle_max=math.radians(10.0), form=EstimatorForm.CURRENT)
    trim = default_disturbances(V)
    assert trim is not None
    return replace(design, augmentation=extend_augmentation(model, design.k, None, trim))


NOISE = ObserverNoise(gps_slow_correlation_s=60.0, course_noise_rad=0.0)
"""The noise of the linear boat below (no course disturbance). With the shipped course noise (0.01 rad per sample)
the filter trusts the azimuth's integration less and, on this boat, the GPS-error state gains nothing."""


@pytest.fixture(scope="module")
def gps_design() -> ControllerDesign:
    return with_kalman_observer(_design(), NOISE, gps_error_state=True, gps_error_limit_m=2.0)


def test_the_gps_error_enters_the_cross_track_only_and_decays_at_its_correlation_time() -> None:
    model = physical_model()
    b_d, c_d = disturbance_directions(model, (Disturbance.GPS_ERROR,))
    np.testing.assert_array_equal(b_d, np.zeros((4, 1)))
    np.testing.assert_array_equal(c_d[:, 0], [1.0, 0.0, 0.0])
    phi = gauss_markov_decay(DT, 60.0)
    assert phi == pytest.approx(math.exp(-DT / 60.0))
    a_a, _, _ = augmented_matrices(model, b_d, c_d, np.array([phi]))
    assert a_a[4, 4] == pytest.approx(phi) and np.all(a_a[4, :4] == 0)


def test_the_gps_error_is_observable_from_the_azimuth_and_not_without_its_decay(gps_design: ControllerDesign) -> None:
    a_a, _, c_a, _, _ = gps_design.matrices()
    na = a_a.shape[0]
    observability = np.vstack([c_a @ np.linalg.matrix_power(a_a, j) for j in range(na)])
    assert np.linalg.matrix_rank(observability) == na
    # without the azimuth row (a position-only fix) the kinematics no longer tell the boat from the fix's error
    # within the random walks' horizon: the mode is then observable only through its decay
    phi = float(np.asarray(gps_design.augmentation.decay)[-1])  # type: ignore[union-attr]
    pbh = np.vstack([a_a - phi * np.eye(na), c_a])
    assert np.linalg.svd(pbh, compute_uv=False)[-1] > 1e-6
    # a GPS error that does not decay is a constant offset on the fix: the same as the boat sitting off the line
    model = physical_model()
    frozen = DisturbanceSpec(disturbances=(Disturbance.GPS_ERROR,), gps_error_correlation_s=1e12)
    with pytest.raises(DesignError, match=r"disturbances \['gps_error'\] are not observable"):
        augment(model, np.zeros((1, 4)), frozen)


def test_the_controller_regulates_the_boats_estimated_position_not_the_fix(gps_design: ControllerDesign) -> None:
    aug = gps_design.augmentation
    assert aug is not None and aug.names == ("rudder_trim", "gps_error")
    np.testing.assert_array_equal(aug.k_d[:, 1], [0.0])
    assert aug.limit[1] == pytest.approx(2.0 / V**2)
    assert np.all(np.abs(gps_design.estimator_poles()) < 1.0)
    # a fix offset the estimator takes for the GPS's error commands nothing
    controller = LqgController(gps_design)
    n = gps_design.model.n_states
    controller.x_hat[n + 1] = 0.3 / V**2
    y = np.array([0.3 / V**2, 0.0, 0.0])
    assert controller.step(y).rudder_rate_rad_s == pytest.approx(0.0, abs=1e-12)
    # while the same offset in the boat's position does
    controller.reset()
    controller.x_hat[:n] = np.linalg.pinv(gps_design.model.c) @ y
    assert abs(controller.step(y).rudder_rate_rad_s) > 1e-3


def test_the_design_with_the_gps_state_keeps_the_robust_criteria_on_the_physical_model(gps_design: ControllerDesign) -> None:
    figures = robustness(gps_design, PerturbationSet(frequency_points=300))
    assert figures.meets(RobustnessCriteria()), figures.table()


def test_the_kalman_design_takes_the_slow_error_out_of_r_only_with_the_state() -> None:
    without = with_kalman_observer(_design(), NOISE)
    with_state = with_kalman_observer(_design(), NOISE, gps_error_state=True)
    assert without.augmentation is not None and without.augmentation.names == ("rudder_trim",)
    # the fix's weight in the position update grows: its white noise alone is no longer swamped by the slow error
    m_without, m_with = without.current_gain(), with_state.current_gain()
    assert abs(m_with[3, 0]) > abs(m_without[3, 0])
    assert with_state.provenance["gps_error_state"] is True
    with pytest.raises(DesignError, match="gps_error_std_m must be finite and positive"):
        with_kalman_observer(_design(), ObserverNoise(gps_slow_m=0.0), gps_error_state=True)
    with pytest.raises(DesignError, match="gps_white_m must be positive"):
        with_kalman_observer(_design(), ObserverNoise(gps_white_m=0.0), gps_error_state=True)


def test_the_controller_file_keeps_the_gps_error_state(tmp_path: Path, gps_design: ControllerDesign) -> None:
    path = save_controller(tmp_path / "controller.yaml", gps_design)
    loaded = load_controller(path)
    aug, back = gps_design.augmentation, loaded.augmentation
    assert aug is not None and back is not None
    assert back.names == aug.names
    for name in ("b_d", "c_d", "g_d", "k_d", "limit", "walk_std", "decay", "step_limit"):
        np.testing.assert_allclose(getattr(back, name), getattr(aug, name), rtol=1e-12, err_msg=name)
    np.testing.assert_allclose(loaded.estimator_poles(), gps_design.estimator_poles(), rtol=1e-9)
    # a file written before the decay existed reads random walks
    data = aug.to_dict()
    data.pop("decay")
    np.testing.assert_array_equal(Augmentation.from_dict(data).decay, [1.0, 1.0])
    data["decay"] = [1.0, 1.5]
    with pytest.raises(ModelFileError, match=r"decay must be 2 numbers in \(0, 1\]"):
        Augmentation.from_dict(data)


def test_extending_an_augmentation_keeps_its_states_and_refuses_nothing_to_add() -> None:
    model = physical_model()
    k = _design().k
    trim = extend_augmentation(model, k, None, DisturbanceSpec(disturbances=(Disturbance.RUDDER_TRIM,)))
    trim = replace(trim, g_d=np.array([[0.1, 0.2, 0.3]]))
    spec = DisturbanceSpec(disturbances=(Disturbance.GPS_ERROR,))
    both = extend_augmentation(model, k, trim, spec)
    assert both.names == ("rudder_trim", "gps_error")
    np.testing.assert_array_equal(both.g_d[0], trim.g_d[0])
    np.testing.assert_array_equal(both.g_d[1], np.zeros(3))
    assert extend_augmentation(model, k, both, spec) is both
    alone = extend_augmentation(model, k, None, spec)
    assert alone.names == ("gps_error",)


def _fly(design: ControllerDesign, *, seed: int, seconds: float = 3000.0, slow_m: float = 0.36,
         correlation_s: float = 60.0, check_steps: int = 0) -> tuple[float, float, float]:
    """(RMS of the fix's error, RMS of the position estimate's error, RMS of the true cross-track), m, after 300 s,
    on the linear boat (the design's own model) with a Gauss-Markov GPS error on the cross-track, white GPS noise
    (0.1 m), velocity noise on the azimuth (0.04 m/s) and a rudder-rate process noise.

    The controller is the current form's equations (fast); for the first `check_steps` steps LqgController runs
    beside it and must agree (no saturation, no clamp reached on this boat)."""
    rng = np.random.default_rng(seed)
    model = design.model
    a_a, b_a, c_a, _, k_a = design.matrices()
    m_gain = design.current_gain()
    n = model.n_states
    phi = math.exp(-DT / correlation_s)
    controller = LqgController(design)
    x, z = np.zeros(n), np.zeros(a_a.shape[0])
    e = slow_m * rng.standard_normal()
    fix, estimate, true = [], [], []
    for k in range(round(seconds / DT)):
        y_true = model.c @ x
        y = y_true + np.array([(e + 0.1 * rng.standard_normal()) / V**2, 0.04 / V * rng.standard_normal() / V,
                               math.radians(0.2) * rng.standard_normal()])
        z_post = z + m_gain @ (y - c_a @ z)
        u = float(-(k_a @ z_post)[0])
        if k < check_steps:
            r = controller.step(y)
            assert r.rudder_rate_rad_s == pytest.approx(u, rel=1e-9, abs=1e-12)
            np.testing.assert_allclose(r.x_hat_filtered, z_post, rtol=1e-9, atol=1e-12)  # type: ignore[arg-type]
        if k * DT >= 300.0:
            position = float(model.c[0] @ z_post[:n])
            fix.append((y[0] - y_true[0]) * V**2)
            estimate.append((position - y_true[0]) * V**2)
            true.append(y_true[0] * V**2)
        z = a_a @ z_post + b_a[:, 0] * u
        x = model.a @ x + model.b[:, 0] * (u + 0.02 * rng.standard_normal())
        e = phi * e + slow_m * math.sqrt(1 - phi**2) * rng.standard_normal()
    rms = [float(np.sqrt(np.mean(np.square(v)))) for v in (fix, estimate, true)]
    return rms[0], rms[1], rms[2]


def test_on_a_linear_boat_the_position_estimate_is_closer_to_the_truth_than_the_fix(gps_design: ControllerDesign) -> None:
    """Measured (6000 s, seeds 1-3): the fix's error 0.43, 0.37, 0.41 m RMS; the position estimate's 0.36, 0.28,
    0.26 m with the state, 0.40, 0.33, 0.37 m without it; the true cross-track follows the estimate's error."""
    without = with_kalman_observer(_design(), NOISE)
    for seed in (1, 2, 3):
        fix, estimate, tse = _fly(gps_design, seed=seed, seconds=6000.0, check_steps=200 if seed == 1 else 0)
        assert estimate < 0.9 * fix, (fix, estimate)
        _, estimate_without, tse_without = _fly(without, seed=seed, seconds=6000.0)
        assert estimate < 0.95 * estimate_without and tse < 0.95 * tse_without, (estimate, estimate_without, tse,
                                                                                 tse_without)


def test_the_configuration_switches_the_gps_state_on_with_its_clamp(tmp_path: Path) -> None:
    shipped = load_design_config(SHIPPED)
    assert shipped.kalman.noise.gps_slow_correlation_s > 0
    text = SHIPPED.read_text().replace("gps_error_state: false", "gps_error_state: true")
    path = tmp_path / "design.yaml"
    path.write_text(text)
    assert load_design_config(path).kalman.gps_error_state is True
    path.write_text(SHIPPED.read_text().replace("gps_error_state: false", "gps_error_state: 1"))
    with pytest.raises(DesignConfigError, match="kalman.gps_error_state must be true or false; found 1"):
        load_design_config(path)
    path.write_text(SHIPPED.read_text().replace("gps_error_limit_m: 2.0", "gps_error_limit_m: -1.0"))
    with pytest.raises(DesignConfigError, match="gps_error_limit_m must be finite and positive"):
        load_design_config(path)


def test_the_tool_designs_the_gps_error_state_with_the_kalman_observer_only(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from atlantis_gnc.tools import design as tool

    bench_model = SHIPPED.parents[2] / "bench" / "bench_control_model.yaml"
    out = tmp_path / "gps.yaml"
    code = tool.main([str(bench_model), "-o", str(out), "--observer", "kalman", "--gps-error-state",
                      "--cross-track-max-m", "0.3", "--return-from-m", "--config", str(SHIPPED)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "GPS-error state on (clamped to 2 m)" in text and "'gps_error'" in text
    design = load_controller(out)
    assert design.augmentation is not None and design.augmentation.names == ("rudder_trim", "gps_error")
    assert {**design.model.provenance, **design.provenance}["gps_error_state"] is True
    code = tool.main([str(bench_model), "-o", str(tmp_path / "okid.yaml"), "--observer", "okid", "--gps-error-state",
                      "--config", str(SHIPPED)])
    err = capsys.readouterr().err
    assert code == 2 and "--gps-error-state is a state of the kalman observer's design" in err
    assert not (tmp_path / "okid.yaml").exists()
