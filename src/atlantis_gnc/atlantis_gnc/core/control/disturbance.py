"""Disturbance states for an offset-free LQG: rudder trim, cross-track drift, and the GPS's slow error.

The identified model (eq. 12, 30-31) maps the rudder-rate command u to the
speed-normalized outputs y = [Y/V^2, psi/V, delta]. It has no term for what
pushes the boat off the line in steady state, so today's LQG settles with an
offset. Two slowly varying disturbances d are added, each a random walk
d(k+1) = d(k) + w(k), w ~ N(0, sigma_w^2 dt), whose size sigma_w is a design
parameter:

rudder trim (rad)
    The rudder angle that acts on the yaw dynamics is the measured one plus a
    bias (the canted motor's yaw moment, a bent rudder, weather helm). The
    model's state is taken to carry the *effective* rudder, so the bias
    appears as an offset on the rudder-angle output only:
    delta_measured = C_delta x - d_trim  (B_d = 0, C_d = -e_delta). This is an
    input disturbance at the rudder angle; at the rudder *rate* (the model's
    input) it would be a ramp of the measured angle, which the rudder sensor
    rules out. It is observable: the yaw (and so psi, Y) responds to the
    effective angle, the sensor reports the measured one.
cross-track drift (Y/V^2 per second)
    A rate of change of the cross-track that the azimuth does not explain
    (a current or leeway not seen in the course, an along-line error of the
    normalization speed). It enters the state as the direction v that the
    model sees as a pure, persistent cross-track offset,
    [C; C A; C A^2] v = [e_Y; e_Y; e_Y] in the least-squares sense (the
    eigenvector of the Y integrator; exactly e_Y for the kinematic model),
    so x(k+1) = A x + B u + dt v d_drift.
GPS error (Y/V^2)
    The GPS's slow position error projected on the cross-track, a
    first-order Gauss-Markov process e(k+1) = phi e(k) + w(k),
    phi = exp(-dt / T_gps), var(w) = sigma_e^2 (1 - phi^2) (stationary std
    sigma_e; both design parameters, params/design/design.yaml). It enters
    the cross-track output only: Y_measured = C_Y x + e (B_d = 0,
    C_d = e_Y). The azimuth comes from the GPS velocity (the course over
    ground), which does not carry the position error, and the rudder sensor
    neither: the model's kinematics (the azimuth integrates into the
    cross-track) tells the boat's position from the fix's slow error, and
    the mode is observable (PBH at z = phi) wherever the cross-track is. The
    controller regulates the boat's estimated position C_Y x, not the fix:
    its feed-forward K_d is 0 (the target calculation would otherwise put
    the *fix* on the line, i.e. move the boat by -e).

Augmented model (n + n_d states)::

    [x; d](k+1) = [[A, B_d], [0, Phi]] [x; d] + [B; 0] u
    y(k)        = [C, C_d] [x; d] + D u

with Phi = diag(decay): 1 for the random walks, phi for the GPS error.

Observer gain. The base block of the augmented gain is the identified G,
exactly (a design where that is not stable is refused), so that with the disturbance estimates right the base-state error
dynamics are A + G C, as identified. The disturbance rows G_d come from a
Kalman design on the augmented model whose noise reproduces G: the identified
model in innovation form, x(k+1) = A x + B u - G e, y = C x + D u + e,
cov(e) = R_e, has the Kalman predictor gain -G exactly (its state is a
function of past outputs); adding the random walks of d with covariance W
and solving the augmented Riccati equation gives a gain whose base block
tends to G as W -> 0 and whose disturbance rows are G_d.

Offset-free control (target calculation). For a disturbance d the steady
state (x_s, u_s) with zero cross-track solves
[[A - I, B], [C_Y, D_Y]] [x_s; u_s] = [-B_d d; -C_dY d]; the command
u = u_s - K (x_hat - x_s) = -K x_hat - K_d d_hat with
K_d = -(N_u + K N_x). The trim needs no feed-forward (K_d = 0: the effective
rudder is already a state); the drift needs a course offset; the GPS error
gets none by construction (above).

Anti-windup (what :mod:`.lqg` does with an augmentation). The estimator
propagates with the rate that actually moved the rudder (the command sent, up
to the stops from the measured angle), so a saturated transient or a rudder at
its stop is no reason to stop estimating: the model's rudder does what the
boat's does, and no phantom trim appears. The estimates freeze only while the
loop holds (a clipped measurement, a command not sent) and for
settle_after_transient_s after a hold or a reset, while the base estimates
re-converge; each update is bounded (RUDDER_TRIM_RATE_LIMIT_RAD_S) and the
estimates are clamped to their limits.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg

from ..common import DesignError, FloatArray, ModelFileError, NonFiniteError, ShapeError, as_matrix, as_vector
from ..model import StateSpaceModel

__all__ = [
    "Disturbance",
    "DisturbanceSpec",
    "Augmentation",
    "disturbance_directions",
    "augmented_matrices",
    "augmented_kalman_gain",
    "disturbance_feedforward",
    "augment",
    "extend_augmentation",
    "gauss_markov_decay",
]

CROSS_TRACK, AZIMUTH, RUDDER = 0, 1, 2
"""Output indices of the line-tracking model."""
RUDDER_TRIM_RATE_LIMIT_RAD_S = math.radians(0.5)
"""Fastest change of the trim estimate, rad/s (3 deg in 6 s). A trim is a canted motor, a bent rudder, weather
helm: it steps or creeps, it does not swing. After a transient at the rate limit, the base estimates are off and
the first unfrozen innovations are large; without a bound on its rate the trim estimate jumped by 15 deg in 5 s
there and took a minute to come back (bench/bench_control.py, the demo's model, 5 m start)."""
SETTLE_AFTER_TRANSIENT_S = 30.0
"""How long the estimates stay frozen after the last held step or a reset, s: the base estimates
must first re-converge (the demo's model's slowest identified observer pole, 0.988, is a 17 s time constant);
updated earlier, the trim took up their error and held a +0.08 m offset for minutes after a 5 m approach."""


class Disturbance(enum.Enum):
    """The disturbance states the design can add; the values name them in the controller file."""

    RUDDER_TRIM = "rudder_trim"
    CROSS_TRACK_DRIFT = "cross_track_drift"
    GPS_ERROR = "gps_error"


@dataclass(frozen=True)
class DisturbanceSpec:
    """What to augment and how fast each disturbance may vary (SI units).

    Parameters
    ----------
    disturbances : which states to add (default both).
    rudder_trim_walk_rad_per_sqrt_s : random-walk size of the trim, rad/sqrt(s).
    cross_track_drift_walk_mps_per_sqrt_s : random-walk size of the drift, (m/s)/sqrt(s).
    innovation_std : std of the innovation per output [Y m, psi rad, delta rad]
        at the design speed (the scale against which the walks are weighed).
    design_speed_mps : speed at which the physical sizes are normalized.
    rudder_trim_limit_rad, cross_track_drift_limit_mps : bounds the estimates are clamped to (anti-windup).
    rudder_trim_rate_limit_rad_s, cross_track_drift_rate_limit_mps_s : fastest change of each estimate
        (inf: unbounded).
    settle_after_transient_s : the estimates stay frozen this long after a held step or a reset.
    gps_error_std_m, gps_error_correlation_s : the GPS error's stationary std (m) and correlation time T_gps (s).
    gps_error_limit_m : bound its estimate is clamped to, m.
    """

    disturbances: tuple[Disturbance, ...] = (Disturbance.RUDDER_TRIM, Disturbance.CROSS_TRACK_DRIFT)
    rudder_trim_walk_rad_per_sqrt_s: float = 0.03
    cross_track_drift_walk_mps_per_sqrt_s: float = 0.01
    innovation_std: tuple[float, float, float] = (0.1, 0.02, 0.005)
    design_speed_mps: float = 2.0
    rudder_trim_limit_rad: float = math.radians(15.0)
    cross_track_drift_limit_mps: float = 0.5
    rudder_trim_rate_limit_rad_s: float = RUDDER_TRIM_RATE_LIMIT_RAD_S
    cross_track_drift_rate_limit_mps_s: float = math.inf
    settle_after_transient_s: float = SETTLE_AFTER_TRANSIENT_S
    gps_error_std_m: float = 0.36
    gps_error_correlation_s: float = 60.0
    gps_error_limit_m: float = 2.0

    def __post_init__(self) -> None:
        kinds = tuple(Disturbance(d) for d in self.disturbances)
        if len(set(kinds)) != len(kinds):
            raise DesignError(f"each disturbance at most once; found {[k.value for k in kinds]}")
        object.__setattr__(self, "disturbances", kinds)
        object.__setattr__(self, "innovation_std", tuple(float(v) for v in self.innovation_std))
        positive = {
            "rudder_trim_walk_rad_per_sqrt_s": self.rudder_trim_walk_rad_per_sqrt_s,
            "cross_track_drift_walk_mps_per_sqrt_s": self.cross_track_drift_walk_mps_per_sqrt_s,
            "design_speed_mps": self.design_speed_mps, "rudder_trim_limit_rad": self.rudder_trim_limit_rad,
            "cross_track_drift_limit_mps": self.cross_track_drift_limit_mps,
            "gps_error_std_m": self.gps_error_std_m, "gps_error_correlation_s": self.gps_error_correlation_s,
            "gps_error_limit_m": self.gps_error_limit_m,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise DesignError(f"{name} must be finite and positive; found {value!r}")
        for name in ("rudder_trim_rate_limit_rad_s", "cross_track_drift_rate_limit_mps_s"):
            value = getattr(self, name)
            if math.isnan(value) or value <= 0:
                raise DesignError(f"{name} must be positive (inf: unbounded); found {value!r}")
        if not (math.isfinite(self.settle_after_transient_s) and self.settle_after_transient_s >= 0):
            raise DesignError(f"settle_after_transient_s must be finite and >= 0; found {self.settle_after_transient_s!r}")
        if len(self.innovation_std) != 3 or not all(math.isfinite(v) and v > 0 for v in self.innovation_std):
            raise DesignError(f"innovation_std needs 3 finite positive values (Y m, psi rad, delta rad); found {self.innovation_std}")


def disturbance_directions(model: StateSpaceModel, disturbances: Sequence[Disturbance]) -> tuple[FloatArray, FloatArray]:
    """(B_d (n, n_d), C_d (q, n_d)) of the disturbances, in the order given (see the module notes)."""
    if model.n_outputs != 3 or not model.is_discrete:
        raise ShapeError(f"the augmentation needs a discrete model with outputs (Y, psi, delta); found "
                         f"{model.n_outputs} outputs, dt_s {model.dt_s}")
    n, q = model.n_states, model.n_outputs
    b_d, c_d = np.zeros((n, len(disturbances))), np.zeros((q, len(disturbances)))
    for j, kind in enumerate(disturbances):
        if kind is Disturbance.RUDDER_TRIM:
            c_d[RUDDER, j] = -1.0
        elif kind is Disturbance.GPS_ERROR:
            c_d[CROSS_TRACK, j] = 1.0
        else:
            e_y = np.zeros(q)
            e_y[CROSS_TRACK] = 1.0
            o = np.vstack([model.c, model.c @ model.a, model.c @ model.a @ model.a])
            v = np.linalg.lstsq(o, np.tile(e_y, 3), rcond=None)[0]
            b_d[:, j] = model.dt_s * v
    return b_d, c_d


def gauss_markov_decay(dt_s: float, correlation_s: float) -> float:
    """phi = exp(-dt / T) of a first-order Gauss-Markov process sampled at dt_s."""
    return math.exp(-dt_s / correlation_s)


def augmented_matrices(
    model: StateSpaceModel, b_d: FloatArray, c_d: FloatArray, decay: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A_a, B_a, C_a) of the augmented model: [[A, B_d], [0, Phi]], [B; 0], [C, C_d]; Phi = diag(decay) (default I)."""
    n, nd = model.n_states, b_d.shape[1]
    phi = np.eye(nd) if decay is None else np.diag(as_vector("decay", decay, nd))
    a_a = np.block([[model.a, b_d], [np.zeros((nd, n)), phi]])
    b_a = np.vstack([model.b, np.zeros((nd, model.n_inputs))])
    c_a = np.hstack([model.c, c_d])
    return a_a, b_a, c_a


def augmented_kalman_gain(
    model: StateSpaceModel, b_d: FloatArray, c_d: FloatArray, *, walk_var: FloatArray, innovation_cov: FloatArray,
    decay: FloatArray | None = None,
) -> FloatArray:
    """Kalman predictor gain, as G_a (x+ = A_a x + ... - G_a e), of the augmented innovation model.

    Noise: w = [-G e; w_d] with cov [[G R G', 0], [0, W]], cross-covariance
    [-G R; 0] with the measurement noise e (cov R). For W = 0 the gain is
    [G; 0] (the identified observer); the design takes the disturbance rows.

    Raises
    ------
    DesignError
        When the Riccati equation has no stabilizing solution (the augmented
        model is not detectable: a disturbance the outputs cannot see).
    """
    g = np.asarray(model.g)
    if model.g is None:
        raise DesignError("the augmentation needs the model's observer gain G")
    n, nd = model.n_states, b_d.shape[1]
    a_a, _, c_a = augmented_matrices(model, b_d, c_d, decay)
    r = as_matrix("innovation_cov", innovation_cov, (model.n_outputs, model.n_outputs))
    w = np.diag(as_vector("walk_var", walk_var, nd))
    q_a = np.block([[g @ r @ g.T, np.zeros((n, nd))], [np.zeros((nd, n)), w]])
    s_a = np.vstack([-g @ r, np.zeros((nd, model.n_outputs))])
    try:
        p = scipy.linalg.solve_discrete_are(a_a.T, c_a.T, q_a, r, s=s_a)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"no Kalman gain for the augmented model (is every disturbance observable?): {exc}") from exc
    gain = (a_a @ p @ c_a.T + s_a) @ np.linalg.inv(c_a @ p @ c_a.T + r)
    result: FloatArray = -gain
    return result


def disturbance_feedforward(model: StateSpaceModel, k: FloatArray, b_d: FloatArray, c_d: FloatArray) -> FloatArray:
    """K_d (m, n_d) of u = -K x_hat - K_d d_hat that holds zero cross-track under d (target calculation).

    Raises
    ------
    DesignError
        When no steady state with zero cross-track exists (a plant zero at z = 1).
    """
    n, m = model.n_states, model.n_inputs
    big = np.block([[model.a - np.eye(n), model.b], [model.c[CROSS_TRACK:CROSS_TRACK + 1], model.d[CROSS_TRACK:CROSS_TRACK + 1]]])
    if big.shape[0] != big.shape[1] or np.linalg.cond(big) > 1e12:
        raise DesignError("the target calculation [[A - I, B], [C_Y, D_Y]] is singular: no steady state on the line "
                          f"(condition number {np.linalg.cond(big):.3g})")
    rhs = -np.vstack([b_d, c_d[CROSS_TRACK:CROSS_TRACK + 1]])
    sol = np.linalg.solve(big, rhs)
    n_x, n_u = sol[:n], sol[n:n + m]
    k_d: FloatArray = -(n_u + k @ n_x)
    return k_d


@dataclass(frozen=True)
class Augmentation:
    """The disturbance states of a controller: directions, observer rows, feed-forward and clamps.

    Shapes: b_d (n, n_d), c_d (q, n_d), g_d (n_d, q) the disturbance rows of
    the augmented observer gain (predictor convention, d+ = d - G_d e), k_d
    (m, n_d), limit (n_d,) in model units (|d_hat| <= limit), walk_std (n_d,)
    per sample and innovation_std (q,), both in model units (what the Kalman
    design used; kept for provenance). step_limit (n_d,): the
    largest change of each estimate per sample, model units (inf: none; files
    without it read inf). settle_steps: the estimates stay frozen this many
    steps after a held step or a reset (files without it read 0). Files with a
    rudder_angle_freeze_rad key (earlier versions) load; the key is ignored.
    decay (n_d,): the diagonal of Phi, each disturbance's d(k+1) = decay d(k) + w, in (0, 1] (1: a random walk;
    exp(-dt / T) for the GPS error; files without it read 1).
    """

    names: tuple[str, ...]
    b_d: FloatArray
    c_d: FloatArray
    g_d: FloatArray
    k_d: FloatArray
    limit: FloatArray
    walk_std: FloatArray
    innovation_std: FloatArray
    step_limit: FloatArray | None = None
    settle_steps: int = 0
    decay: FloatArray | None = None

    def __post_init__(self) -> None:
        if isinstance(self.settle_steps, bool) or not isinstance(self.settle_steps, int) or self.settle_steps < 0:
            raise ShapeError(f"settle_steps must be an integer >= 0; found {self.settle_steps!r}")
        names = tuple(str(v) for v in self.names)
        for name in names:
            Disturbance(name)
        nd = len(names)
        if nd == 0 or len(set(names)) != nd:
            raise ShapeError(f"an augmentation needs distinct disturbance names; found {names}")
        b_d = as_matrix("b_d", self.b_d, (None, nd))
        c_d = as_matrix("c_d", self.c_d, (None, nd))
        g_d = as_matrix("g_d", self.g_d, (nd, c_d.shape[0]))
        k_d = as_matrix("k_d", self.k_d, (None, nd))
        limit = as_vector("limit", self.limit, nd)
        if not np.all(limit > 0):
            raise ShapeError(f"disturbance limits must be positive; found {limit.tolist()}")
        set_ = object.__setattr__
        for name, value in (("names", names), ("b_d", b_d), ("c_d", c_d), ("g_d", g_d), ("k_d", k_d), ("limit", limit),
                            ("walk_std", as_vector("walk_std", self.walk_std, nd)),
                            ("innovation_std", as_vector("innovation_std", self.innovation_std, c_d.shape[0])),
                            ("step_limit", _step_limit(self.step_limit, nd)), ("decay", _decay(self.decay, nd))):
            set_(self, name, value)

    @property
    def n_disturbances(self) -> int:
        return len(self.names)

    def bound(self, d: FloatArray, prior: FloatArray | None = None) -> FloatArray:
        """d (n_d,) clamped to +-limit and, given the prior estimate, to prior +- step_limit."""
        if prior is not None:
            d = np.clip(d, prior - self.step_limit, prior + self.step_limit)
        bounded: FloatArray = np.clip(d, -self.limit, self.limit)
        return bounded

    def check_against(self, model: StateSpaceModel) -> None:
        """Raise ShapeError unless the shapes fit `model`."""
        n, q, m = model.n_states, model.n_outputs, model.n_inputs
        for name, have, want in (("b_d", self.b_d.shape[0], n), ("c_d", self.c_d.shape[0], q), ("k_d", self.k_d.shape[0], m)):
            if have != want:
                raise ShapeError(f"augmentation {name} has {have} rows; the model needs {want}")

    def matrices(self, model: StateSpaceModel, k: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(A_a, B_a, C_a, G_a, K_a) of the augmented controller on `model` with base gain `k`."""
        a_a, b_a, c_a = augmented_matrices(model, self.b_d, self.c_d, self.decay)
        g_a = np.vstack([np.asarray(model.g), self.g_d])
        k_a = np.hstack([k, self.k_d])
        return a_a, b_a, c_a, g_a, k_a

    def to_dict(self) -> dict[str, Any]:
        return {
            "names": list(self.names), "b_d": self.b_d.tolist(), "c_d": self.c_d.tolist(), "g_d": self.g_d.tolist(),
            "k_d": self.k_d.tolist(), "limit": self.limit.tolist(), "walk_std": self.walk_std.tolist(),
            "innovation_std": self.innovation_std.tolist(),
            "step_limit": np.asarray(self.step_limit).tolist(), "settle_steps": self.settle_steps,
            "decay": np.asarray(self.decay).tolist(),
        }

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "<dict>") -> Augmentation:
        if not isinstance(data, Mapping):
            raise ModelFileError(f"{source}: 'augmentation' must be a mapping; found {type(data).__name__}")
        keys = ("names", "b_d", "c_d", "g_d", "k_d", "limit", "walk_std", "innovation_std")
        missing = [k for k in keys if k not in data]
        if missing:
            raise ModelFileError(f"{source}: 'augmentation' is missing {', '.join(missing)}")
        optional = {k: data[k] for k in ("step_limit", "settle_steps", "decay") if k in data}
        try:
            return cls(**{k: data[k] for k in keys}, **optional)
        except (ShapeError, NonFiniteError, ValueError, TypeError) as exc:
            raise ModelFileError(f"{source}: invalid augmentation: {exc}") from exc


def augment(model: StateSpaceModel, k: FloatArray, spec: DisturbanceSpec) -> Augmentation:
    """The augmentation of `spec` for `model` and base gain `k` (see the module notes).

    Raises
    ------
    DesignError
        When the model has no G, a disturbance is not observable, the augmented
        observer is not stable, or no steady state on the line exists.
    """
    if model.g is None:
        raise DesignError("the augmentation needs the model's observer gain G")
    kinds = spec.disturbances
    b_d, c_d = disturbance_directions(model, kinds)
    innovation_std = _innovation_std(model, spec)
    walk_std, limit, step, decay = (np.array(v) for v in zip(*(_kind_parameters(model, kind, spec) for kind in kinds),
                                                                strict=True))
    a_a, _, c_a = augmented_matrices(model, b_d, c_d, decay)
    _require_observable(a_a, c_a, [k.value for k in kinds], decay)
    gain = augmented_kalman_gain(model, b_d, c_d, walk_var=walk_std**2, innovation_cov=np.diag(innovation_std**2),
                                 decay=decay)
    g_d = gain[model.n_states:]
    g_a = np.vstack([np.asarray(model.g), g_d])
    radius = float(np.max(np.abs(np.linalg.eigvals(a_a + g_a @ c_a))))
    if radius >= 1.0:
        # no fallback to the whole augmented Kalman gain: where the identified G cannot carry the
        # disturbance rows, the model has been seen to be wrong enough that its designs limit-cycle
        raise DesignError(f"the augmented observer A_a + G_a C_a with the identified G is not stable (spectral radius "
                          f"{radius:.4f}; the slowest pole of A + G C is {np.max(np.abs(model.observer_poles())):.4f}); "
                          "smaller random walks, fewer disturbances, or a faster identified observer")
    k_d = _feedforward(model, np.asarray(k, dtype=float), b_d, c_d, kinds)
    return Augmentation(names=tuple(k.value for k in kinds), b_d=b_d, c_d=c_d, g_d=g_d, k_d=k_d,
                        limit=limit, walk_std=walk_std, innovation_std=innovation_std,
                        step_limit=step,
                        settle_steps=round(spec.settle_after_transient_s / model.dt_s), decay=decay)


def extend_augmentation(model: StateSpaceModel, k: FloatArray, augmentation: Augmentation | None,
                        spec: DisturbanceSpec) -> Augmentation:
    """`augmentation` (None: none) with the disturbances of `spec` it lacks appended, for an observer designed
    elsewhere (core.design.observer): their observer rows are zero here, the caller designs the whole gain.

    The new states' directions, decay, walk, limits and feed-forward are those :func:`augment` gives them; the
    existing ones are kept as they are (and so are the freeze settings, when there is an augmentation).

    Raises
    ------
    DesignError
        When a disturbance is not observable, or no steady state on the line exists.
    """
    have = () if augmentation is None else tuple(Disturbance(n) for n in augmentation.names)
    new = tuple(kind for kind in spec.disturbances if kind not in have)
    if not new:
        if augmentation is None:
            raise DesignError("extend_augmentation needs at least one disturbance")
        return augmentation
    b_new, c_new = disturbance_directions(model, new)
    walk, limit, step, decay = (np.array(v) for v in zip(*(_kind_parameters(model, kind, spec) for kind in new),
                                                          strict=True))
    k_new = _feedforward(model, np.asarray(k, dtype=float), b_new, c_new, new)
    q = model.n_outputs
    if augmentation is None:
        combined = Augmentation(names=tuple(kind.value for kind in new), b_d=b_new, c_d=c_new, g_d=np.zeros((len(new), q)),
                                k_d=k_new, limit=limit, walk_std=walk, innovation_std=_innovation_std(model, spec),
                                step_limit=step,
                                settle_steps=round(spec.settle_after_transient_s / model.dt_s), decay=decay)
    else:
        a = augmentation
        combined = replace(a, names=a.names + tuple(kind.value for kind in new), b_d=np.hstack([a.b_d, b_new]),
                           c_d=np.hstack([a.c_d, c_new]), g_d=np.vstack([a.g_d, np.zeros((len(new), q))]),
                           k_d=np.hstack([a.k_d, k_new]), limit=np.concatenate([a.limit, limit]),
                           walk_std=np.concatenate([a.walk_std, walk]),
                           step_limit=np.concatenate([np.asarray(a.step_limit), step]),
                           decay=np.concatenate([np.asarray(a.decay), decay]))
    a_a, _, c_a = augmented_matrices(model, combined.b_d, combined.c_d, combined.decay)
    _require_observable(a_a, c_a, list(combined.names), np.asarray(combined.decay))
    return combined


def _innovation_std(model: StateSpaceModel, spec: DisturbanceSpec) -> FloatArray:
    """spec.innovation_std in the model's units at the design speed."""
    v = spec.design_speed_mps
    powers = (model.normalization.cross_track_power, model.normalization.azimuth_power, 0)
    return np.array([s / v**p for s, p in zip(spec.innovation_std, powers, strict=True)])


def _kind_parameters(model: StateSpaceModel, kind: Disturbance, spec: DisturbanceSpec) -> tuple[float, float, float, float]:
    """(walk std per sample, limit, step limit per sample, decay) of one disturbance, model units."""
    dt, v = model.dt_s, spec.design_speed_mps
    scale = v**model.normalization.cross_track_power  # metres per cross-track model unit at the design speed
    if kind is Disturbance.RUDDER_TRIM:
        return (spec.rudder_trim_walk_rad_per_sqrt_s * math.sqrt(dt), spec.rudder_trim_limit_rad,
                spec.rudder_trim_rate_limit_rad_s * dt, 1.0)
    if kind is Disturbance.GPS_ERROR:
        phi = gauss_markov_decay(dt, spec.gps_error_correlation_s)
        return (spec.gps_error_std_m * math.sqrt(1.0 - phi**2) / scale, spec.gps_error_limit_m / scale, math.inf, phi)
    return (spec.cross_track_drift_walk_mps_per_sqrt_s * math.sqrt(dt) / scale, spec.cross_track_drift_limit_mps / scale,
            spec.cross_track_drift_rate_limit_mps_s * dt / scale, 1.0)


def _feedforward(model: StateSpaceModel, k: FloatArray, b_d: FloatArray, c_d: FloatArray,
                 kinds: Sequence[Disturbance]) -> FloatArray:
    """K_d of the target calculation, 0 for the GPS error (the boat, C_Y x, is regulated, not the fix)."""
    k_d = disturbance_feedforward(model, k, b_d, c_d)
    for j, kind in enumerate(kinds):
        if kind is Disturbance.GPS_ERROR:
            k_d[:, j] = 0.0
    return k_d


def _step_limit(value: Any, nd: int) -> FloatArray:
    """The per-sample bound on each estimate's change (n_d,), positive, inf for none (the default)."""
    if value is None:
        return np.full(nd, math.inf)
    try:
        limit = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"step_limit must be {nd} positive numbers (inf: none); found {value!r}") from exc
    if limit.shape != (nd,) or np.any(np.isnan(limit)) or np.any(limit <= 0):
        raise ShapeError(f"step_limit must be {nd} positive numbers (inf: none); found {np.asarray(value).tolist()}")
    return limit


def _require_observable(a_a: FloatArray, c_a: FloatArray, names: Sequence[str], decay: FloatArray | None = None) -> None:
    """PBH test at each disturbance's own eigenvalue (z = 1 for the random walks, phi for the GPS error):
    rank [A_a - z I; C_a] = n_a."""
    na = a_a.shape[0]
    modes = [1.0] if decay is None else sorted({float(z) for z in np.asarray(decay)})
    for z in modes:
        pbh = np.vstack([a_a - z * np.eye(na), c_a])
        s = np.linalg.svd(pbh, compute_uv=False)
        if s[-1] < 1e-9 * max(s[0], 1.0):
            raise DesignError(f"the disturbances {list(names)} are not observable from (Y, psi, delta) on this model "
                              f"(smallest singular value of [A_a - {z:.6g} I; C_a] {s[-1]:.3g})")


def _decay(value: Any, nd: int) -> FloatArray:
    """Phi's diagonal (n_d,), each in (0, 1]; 1 (random walks) for none."""
    if value is None:
        return np.ones(nd)
    try:
        decay = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"decay must be {nd} numbers in (0, 1]; found {value!r}") from exc
    if decay.shape != (nd,) or not np.all((decay > 0) & (decay <= 1)):
        raise ShapeError(f"decay must be {nd} numbers in (0, 1]; found {np.asarray(value).tolist()}")
    return decay
