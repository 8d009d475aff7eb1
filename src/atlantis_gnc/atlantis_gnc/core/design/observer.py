"""The LQG's observer designed from the sensors' noise and an input process noise (a Kalman gain, current form).

The paper (section 6) takes OKID's observer gain G as the estimator: a
one-step predictor fitted to the identification data, not a robustness
design. Here the same estimator structure (:mod:`atlantis_gnc.core.control.lqg`,
either form, with the disturbance states of :mod:`atlantis_gnc.core.control.disturbance`)
gets a gain designed on the augmented model (A_a, B_a, C_a) instead:

    R = diag(sigma_Y^2, sigma_psi^2, sigma_delta^2)       at the design speed V_d, in the model's units:
        sigma_Y   = sqrt(sigma_white^2 + sigma_slow^2) / V_d^p_Y   (the slow GPS error taken as white),
                  = sigma_white / V_d^p_Y                          (with the GPS-error state),
        sigma_psi = (sigma_velocity / V_d) / V_d^p_psi             (the course of the GPS velocity),
        sigma_delta = the rudder-angle sensor's noise;
    Q = q_u^2 B_a B_a'                         input noise at the rudder rate: as q_u grows the loop recovers
                                               the LQR's (loop-transfer recovery at the plant input, Doyle and
                                               Stein, IEEE TAC 26(1), 1981)
      + q_psi^2 v_psi v_psi'                   course disturbances (waves' sway, a varying current); v_psi the
                                               state direction of a persistent course offset, C A^j v_psi = [j dt, 1, 0]
      + sigma_trim^2 dt on the rudder-trim state   (its random walk, rad/sqrt(s))
      + (sigma_slow / V_d^p_Y)^2 (1 - phi^2) on the GPS-error state   (its Gauss-Markov driving noise,
                                               phi = exp(-dt / T_gps): stationary std sigma_slow).

The GPS-error state (``gps_error_state``: :mod:`atlantis_gnc.core.control.disturbance`, Y_measured = C_Y x + e,
e(k+1) = phi e(k) + w) takes the slow error out of R and into the model: the azimuth, from the GPS velocity,
does not carry it, so the estimator tells the boat's position from the fix's slow error through the kinematics,
and the controller regulates C_Y x. It trades the measured cross-track (STE: the fix, which the boat no longer
follows) for the true one (TSE).

P is the stabilizing solution of the filter Riccati equation for
(A_a, C_a, Q, R); the current-form gain is M_a = P C_a' (C_a P C_a' + R)^-1
(x(k|k) = x(k|k-1) + M_a (y - C_a x(k|k-1))), and the predictor-convention
gain the controller file stores is G_a = -A_a M_a, so that
M_a = -A_a^-1 G_a, the current form's gain (:meth:`ControllerDesign.current_gain`),
and the error dynamics are A_a + G_a C_a = A_a (I - M_a C_a). The base rows
of G_a become the model's G, the disturbance rows the augmentation's g_d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from ..common import DesignError, FloatArray
from ..control import ControllerDesign, Disturbance, DisturbanceSpec, EstimatorForm
from ..control.disturbance import extend_augmentation
from ..model import StateSpaceModel

__all__ = ["ObserverNoise", "kalman_gain", "with_kalman_observer", "course_direction", "gps_error_spec"]

CROSS_TRACK, AZIMUTH, RUDDER = 0, 1, 2
_REGULARIZATION = 1e-14
"""Added to Q's diagonal so the Riccati equation has a unique stabilizing solution when Q is singular."""


@dataclass(frozen=True)
class ObserverNoise:
    """The sensors' noise and the process noise of the observer design (SI units at the boat).

    gps_white_m : white GPS position noise per fix, m (per axis).
    gps_slow_m : the slow GPS error's standard deviation, m (taken as white without the GPS-error state).
    gps_slow_correlation_s : its correlation time T_gps in the design, s (the GPS-error state only; default 1 s,
        params/design/design.yaml's, tuned on the envelope rather than the physical 30-120 s).
    gps_velocity_mps : white GPS velocity noise per axis, m/s.
    rudder_angle_rad : rudder-angle sensor noise, rad.
    input_noise_rad_s : q_u, the rudder-rate input noise per sample, rad/s (the loop-transfer-recovery knob).
    course_noise_rad : q_psi, the course disturbance per sample, rad (0: none).
    rudder_trim_walk_rad_per_sqrt_s : the rudder trim's random walk, rad/sqrt(s).
    design_speed_mps : V_d, where the noises are normalized, m/s.
    """

    gps_white_m: float = 0.1
    gps_slow_m: float = 0.36
    gps_slow_correlation_s: float = 1.0
    gps_velocity_mps: float = 0.04
    rudder_angle_rad: float = math.radians(0.2)
    input_noise_rad_s: float = 0.1
    course_noise_rad: float = 0.01
    rudder_trim_walk_rad_per_sqrt_s: float = math.radians(0.05)
    design_speed_mps: float = 2.0

    def __post_init__(self) -> None:
        for name in ("gps_velocity_mps", "rudder_angle_rad", "design_speed_mps", "input_noise_rad_s",
                     "gps_slow_correlation_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
                raise DesignError(f"observer noise {name} must be finite and positive; found {value!r}")
        for name in ("gps_white_m", "gps_slow_m", "course_noise_rad", "rudder_trim_walk_rad_per_sqrt_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
                raise DesignError(f"observer noise {name} must be finite and >= 0; found {value!r}")
        if self.gps_white_m == 0 and self.gps_slow_m == 0:
            raise DesignError("observer noise: gps_white_m and gps_slow_m cannot both be 0 (a perfect fix)")


def course_direction(model: StateSpaceModel, steps: int = 5) -> FloatArray:
    """v (n,) with C A^j v = [j dt, 1, 0] for j < steps (least squares): a persistent course offset, model units."""
    rows = np.vstack([model.c @ np.linalg.matrix_power(model.a, j) for j in range(steps)])
    target = np.concatenate([[j * model.dt_s, 1.0, 0.0] for j in range(steps)])
    v: FloatArray = np.linalg.lstsq(rows, target, rcond=None)[0]
    return v


def kalman_gain(design: ControllerDesign, noise: ObserverNoise) -> tuple[FloatArray, FloatArray]:
    """(M_a (n_a, 3), G_a (n_a, 3)) of the Kalman observer of `noise` on `design`'s augmented model.

    Raises
    ------
    DesignError
        For a model that is not the line-tracking one, a Riccati equation without a stabilizing solution, or
        an observer that is not stable.
    """
    model = design.model
    if model.n_outputs != 3 or model.n_inputs != 1:
        raise DesignError("the line-tracking observer needs a model with outputs (Y, psi, delta) and one input")
    a_a, b_a, c_a, _, _ = design.matrices()
    n, na = model.n_states, a_a.shape[0]
    v = noise.design_speed_mps
    py, ppsi = model.normalization.cross_track_power, model.normalization.azimuth_power
    names = () if design.augmentation is None else design.augmentation.names
    gps_state = Disturbance.GPS_ERROR.value in names
    if gps_state and noise.gps_white_m == 0:
        raise DesignError("observer noise: with the GPS-error state the fix's white noise gps_white_m must be positive")
    sigma_y2 = noise.gps_white_m**2 + (0.0 if gps_state else noise.gps_slow_m**2)
    r = np.diag([sigma_y2 / v ** (2 * py), (noise.gps_velocity_mps / v) ** 2 / v ** (2 * ppsi),
                 noise.rudder_angle_rad**2])
    q = noise.input_noise_rad_s**2 * (b_a @ b_a.T)
    if noise.course_noise_rad > 0:
        vpsi = course_direction(model) * (noise.course_noise_rad / v**ppsi)
        q[:n, :n] += np.outer(vpsi, vpsi)
    for j, name in enumerate(names):
        if name == "rudder_trim":
            q[n + j, n + j] += noise.rudder_trim_walk_rad_per_sqrt_s**2 * model.dt_s
        elif name == Disturbance.GPS_ERROR.value:
            phi = float(np.asarray(design.augmentation.decay)[j])  # type: ignore[union-attr]
            q[n + j, n + j] += (noise.gps_slow_m / v**py) ** 2 * (1.0 - phi**2)
        else:  # a disturbance this design has no noise for: the augmentation's own walk
            q[n + j, n + j] += float(np.asarray(design.augmentation.walk_std)[j]) ** 2  # type: ignore[union-attr]
    q += _REGULARIZATION * np.eye(na)
    try:
        p = scipy.linalg.solve_discrete_are(a_a.T, c_a.T, q, r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"no Kalman observer for this model (is it detectable from Y, psi, delta?): {exc}") from exc
    m_gain: FloatArray = p @ c_a.T @ np.linalg.inv(c_a @ p @ c_a.T + r)
    g_gain: FloatArray = -a_a @ m_gain
    radius = float(np.max(np.abs(np.linalg.eigvals(a_a + g_gain @ c_a))))
    if radius >= 1.0:
        raise DesignError(f"the designed observer is not stable (spectral radius {radius:.4f})")
    return m_gain, g_gain


def gps_error_spec(noise: ObserverNoise, *, limit_m: float) -> DisturbanceSpec:
    """The GPS-error disturbance of `noise` (std gps_slow_m, correlation gps_slow_correlation_s), clamped to limit_m.

    Raises
    ------
    DesignError
        When gps_slow_m is 0 (no slow error to estimate) or limit_m is not positive.
    """
    return DisturbanceSpec(disturbances=(Disturbance.GPS_ERROR,), gps_error_std_m=noise.gps_slow_m,
                           gps_error_correlation_s=noise.gps_slow_correlation_s, gps_error_limit_m=limit_m,
                           design_speed_mps=noise.design_speed_mps)


def with_kalman_observer(design: ControllerDesign, noise: ObserverNoise, *, gps_error_state: bool = False,
                         gps_error_limit_m: float = 2.0) -> ControllerDesign:
    """`design` with its observer gain replaced by the Kalman gain of `noise` (model G and disturbance rows).

    With `gps_error_state` the design's augmentation first gains the GPS-error state (:func:`gps_error_spec`,
    its estimate clamped to +-gps_error_limit_m; no feed-forward: the boat's C_Y x is regulated), and the
    slow error leaves R. The controller file keeps the OKID gain in the provenance (``okid_g``) so the
    paper's observer can be compared. The design must be an LQG in the current form (the form the gain is
    designed for).

    Raises
    ------
    DesignError
        From :func:`kalman_gain`, or when the base block A + G C is not stable (the controller file's check).
    """
    if design.form is not EstimatorForm.CURRENT:
        raise DesignError("the Kalman observer is designed for the current estimator form (--form current)")
    if gps_error_state:
        design = replace(design, augmentation=extend_augmentation(design.model, design.k, design.augmentation,
                                                                  gps_error_spec(noise, limit_m=gps_error_limit_m)))
    _, g_a = kalman_gain(design, noise)
    n = design.model.n_states
    model = design.model.replace(g=g_a[:n])
    augmentation = None if design.augmentation is None else replace(design.augmentation, g_d=g_a[n:])
    provenance = {**design.provenance, "observer": "kalman", "observer_noise": dict(noise.__dict__),
                  "gps_error_state": bool(gps_error_state),
                  "okid_g": np.asarray(design.model.g).tolist()}
    return replace(design, model=model, augmentation=augmentation, provenance=provenance)
