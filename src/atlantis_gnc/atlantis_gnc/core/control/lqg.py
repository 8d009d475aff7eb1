"""The LQG line-tracking controller of section 6.1 (eq. 30-31), its two estimator
forms, the disturbance states, and the controller file.

Predictor form, the paper's (the command at k uses the estimate x_hat(k|k-1)):

    u(k)         = sat(-K_a x_hat(k|k-1))                                  (eq. 30)
    x_hat(k+1|k) = A_a x_hat + B_a u(k) - G_a (y(k) - C_a x_hat - D u(k))   (eq. 31)

Current form (the command at k uses the fix at k; Franklin, Powell and Workman,
"Digital control of dynamic systems", sec. 8.3), with M = -A_a^-1 G_a so that
the estimate propagates exactly as in the predictor form (same error
dynamics A_a + G_a C_a):

    x_hat(k|k)   = x_hat(k|k-1) + M (y(k) - C_a x_hat(k|k-1) - D u(k))
    u(k)         = sat(-K_a x_hat(k|k))        (D u(k) solved for: u appears on both sides)
    x_hat(k+1|k) = A_a x_hat(k|k) + B_a u(k)

With no augmentation A_a, B_a, C_a, G_a, K_a are the identified A, B, C, G and
the LQR's K. With disturbance states (:mod:`.disturbance`) x_hat = [x; d] and
K_a = [K, K_d]. Anti-windup on the estimator side: the estimate propagates
with the rudder rate that actually moved the rudder, the command sent (clipped
to the rate limit, which the actuator shares) further clipped so that the
measured angle plus one period of it stays within the stops (a command into a
stop moves the rudder only up to it). The model then sees what the boat sees,
so the disturbance estimates keep converging through a saturated transient.
They are not updated only when the caller says the loop holds
(``step(y, hold=True)``: a clipped measurement, a command that will not be
sent), and LqgController.step keeps them so for the augmentation's
settle_steps after a hold or a reset (the base states then take the
identified G alone, M_0 = -A^-1 G in the current form, so the prior still
obeys eq. 31); each update is bounded by its step_limit, the estimates are
always clamped to the augmentation's limits, and predict() keeps them as they
are.

Per GNC step, by stamps (what a caller such as core.control.control_loop does)::

    controller.reset(keep=("rudder_trim",))   # new line / end of a turn (the trim is body-fixed)
    controller.predict(u_in_force)            # once per missing period
    r = controller.step(y, hold=clipped)      # hold: the measurement was clipped or will not be acted on
    controller.command_sent(u_sent)           # only when the command sent differs from r.rudder_rate_rad_s

The command actually sent (after saturation, a hold, a turn) propagates the
estimator: :meth:`LqgController.command_sent` redoes the last propagation with
it, :meth:`LqgController.predict` advances one period without a measurement.
The same step runs the full-state kinematic LQR (eq. 22-25) for comparison:
there x_hat is the measurement.
"""

from __future__ import annotations

import enum
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..common import (
    ACTUATOR_RUDDER_RATE_LIMIT_RAD_S,
    ACTUATOR_RUDDER_STOP_RAD,
    GNC_PERIOD_S,
    AtlantisGncError,
    DesignError,
    FloatArray,
    ModelFileError,
    NonFiniteError,
    RateLimitError,
    ShapeError,
    WeightsError,
    as_matrix,
    as_vector,
    read_versioned_yaml,
    require_keys,
    require_matrix_size,
    require_number,
    write_versioned_yaml,
    yaml_safe,
)
from ..model import StateSpaceModel
from .disturbance import RUDDER as RUDDER_OUTPUT
from .disturbance import Augmentation, DisturbanceSpec, augment
from .lqr import BrysonWeights, design_lqr, is_stable

if TYPE_CHECKING:
    import control

__all__ = [
    "ControllerKind",
    "EstimatorForm",
    "ControllerDesign",
    "controller_system",
    "LqgStepResult",
    "LqgController",
    "LqgSequenceError",
    "lqg_step",
    "propagate",
    "rudder_rate_moved",
    "TrackErrorValues",
    "measurement",
    "design_controller",
    "save_controller",
    "load_controller",
    "CONTROLLER_FILE_FORMAT",
    "CONTROLLER_FILE_VERSION",
    "ACTUATOR_RUDDER_RATE_LIMIT_RAD_S",
]



class TrackErrorValues(Protocol):
    """What the controller reads of a track error (atlantis_msgs/TrackError or guidance.TrackError)."""

    cross_track_m: float
    azimuth_error_rad: float
    rudder_angle_rad: float
    cross_track_normalized: float
    azimuth_error_normalized: float


def measurement(error: TrackErrorValues, *, normalized: bool, cross_track_limit_m: float = math.inf) -> FloatArray:
    """y = [Y, psi, delta] (3,) in the model's units: physical, or speed-normalized (eq. 26-28).

    The cross-track is scaled down to `cross_track_limit_m` when it is larger, so a
    far start, or the end of a turn, asks for an intercept rather than a saturated loop.
    """
    if normalized:
        y = np.array([error.cross_track_normalized, error.azimuth_error_normalized, error.rudder_angle_rad])
    else:
        y = np.array([error.cross_track_m, error.azimuth_error_rad, error.rudder_angle_rad])
    if abs(error.cross_track_m) > cross_track_limit_m:
        y[0] *= cross_track_limit_m / abs(error.cross_track_m)
    return y


CONTROLLER_FILE_FORMAT = "atlantis_gnc/controller"
CONTROLLER_FILE_VERSION = 2
"""Version 2 adds `form` and `augmentation`; version 1 files (predictor form, no augmentation) still load."""
_READABLE_VERSIONS = (2, 1)


class ControllerKind(enum.IntEnum):
    """Values match atlantis_msgs/ControllerState.kind."""

    LQG = 0
    KINEMATIC_LQR = 1


class EstimatorForm(enum.Enum):
    """Which estimate the command uses: x_hat(k|k-1) (the paper's) or x_hat(k|k)."""

    PREDICTOR = "predictor"
    CURRENT = "current"


class LqgSequenceError(AtlantisGncError, RuntimeError):
    """A controller call out of sequence (command_sent without a step to correct)."""


@dataclass(frozen=True)
class ControllerDesign:
    """A model, its LQR gain K (m, n), the rudder-rate limit (rad/s), the estimator form and the disturbance states.

    `rudder_stop_rad` is the rudder's stops (rad): the estimator propagates
    with the rate that moves the measured angle no further than them
    (:func:`rudder_rate_moved`).

    For LQG the model carries the observer gain G. For the kinematic LQR the
    model's outputs are its states (C = I) and no estimator runs (no form, no
    augmentation). `k` is the gain on the model's states; with an
    augmentation the command also feeds forward the disturbance estimates
    (`augmentation.k_d`).
    """

    kind: ControllerKind
    model: StateSpaceModel
    k: FloatArray
    rudder_rate_limit_rad_s: float
    weights: BrysonWeights | None = None
    provenance: Mapping[str, Any] = field(default_factory=dict)
    form: EstimatorForm = EstimatorForm.PREDICTOR
    augmentation: Augmentation | None = None
    rudder_stop_rad: float = ACTUATOR_RUDDER_STOP_RAD

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", ControllerKind(self.kind))
        object.__setattr__(self, "form", EstimatorForm(self.form))
        object.__setattr__(self, "k", as_matrix("K", self.k, (self.model.n_inputs, self.model.n_states)))
        object.__setattr__(self, "provenance", dict(self.provenance))
        if not self.model.is_discrete:
            raise DesignError("the controller runs at the GNC period: its model must be discrete (dt_s > 0)")
        limit = self.rudder_rate_limit_rad_s
        if not (isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0):
            raise DesignError(f"rudder_rate_limit_rad_s must be positive; found {limit!r}")
        if limit > ACTUATOR_RUDDER_RATE_LIMIT_RAD_S:
            raise DesignError(f"rudder_rate_limit_rad_s must be at most the actuator's {ACTUATOR_RUDDER_RATE_LIMIT_RAD_S} "
                              f"rad/s (the CAN database); found {limit!r}")
        stop = self.rudder_stop_rad
        if isinstance(stop, bool) or not isinstance(stop, (int, float)) or not (math.isfinite(stop) and 0 < stop < math.pi / 2):
            raise DesignError(f"rudder_stop_rad must be an angle in (0, pi/2), rad; found {stop!r}")
        object.__setattr__(self, "rudder_stop_rad", float(stop))
        if self.kind is ControllerKind.LQG:
            if self.model.g is None:
                raise DesignError("an LQG design needs a model with an observer gain G")
            if not self.model.is_observer_stable():
                raise DesignError("an LQG design needs A + G C stable")
            if self.augmentation is not None:
                self.augmentation.check_against(self.model)
            if self.form is EstimatorForm.CURRENT:
                a_a = self.matrices()[0]
                if np.linalg.cond(a_a) > 1e12:
                    raise DesignError("the current estimator form needs an invertible A (M = -A^-1 G)")
        else:
            if not np.allclose(self.model.c, np.eye(self.model.n_states)) or self.model.n_outputs != self.model.n_states:
                raise DesignError("a kinematic LQR needs every state measured (C = I)")
            if self.augmentation is not None or self.form is not EstimatorForm.PREDICTOR:
                raise DesignError("a kinematic LQR has no estimator: no augmentation, form predictor")

    # ------------------------------------------------------------ python-control
    def to_control(self) -> control.StateSpace:
        """The compensator from the model's outputs y (q, model units) to the unsaturated command u (rad/s).

        A discrete StateSpace at dt_s (:func:`controller_system`: either estimator form, with the
        disturbance states; the kinematic LQR is the static gain u = -K y), inputs named as the model's
        outputs and the output as its input. It carries the sign: u = C(z) y, so the loop with the plant
        is positive feedback (:meth:`loop_to_control`).
        """
        import control

        c = controller_system(self)
        return control.ss(c.A, c.B, c.C, c.D, c.dt, inputs=list(self.model.output_names),
                          outputs=list(self.model.input_names), name="atlantis_controller")

    def loop_to_control(self) -> control.StateSpace:
        """The closed loop of the model and the compensator, without saturation: input r added to the
        command (u = C(z) y + r), outputs y. Its poles are those of A - B K and of the estimator
        A_a + G_a C_a (the separation principle); the disturbance modes of an augmentation are not in the
        plant, so they appear only as estimator poles."""
        import control

        plant = self.model.to_control()
        loop = control.feedback(plant, self.to_control(), sign=1)
        return control.ss(loop.A, loop.B, loop.C, loop.D, loop.dt, inputs=list(self.model.input_names),
                          outputs=list(self.model.output_names), name="atlantis_loop")

    @classmethod
    def from_control(cls, plant: control.StateSpace | control.TransferFunction | StateSpaceModel, k: Any, *,
                     rudder_rate_limit_rad_s: float, kind: ControllerKind = ControllerKind.LQG, g: Any = None,
                     form: EstimatorForm = EstimatorForm.PREDICTOR, normalization: Any = None,
                     speed_floor_mps: float | None = None, weights: BrysonWeights | None = None,
                     provenance: Mapping[str, Any] | None = None) -> ControllerDesign:
        """A design from a python-control plant and a gain K (e.g. ``control.dlqr(plant, Q, R)[0]``).

        `g` is the observer gain (n, q) with A + G C stable (python-control's estimator gain L of
        x+ = A x + B u + L (y - C x) is G = -L); an LQG needs it, unless `plant` is a StateSpaceModel that
        has one. The normalization and speed floor are those the plant's outputs were measured with
        (default: the StateSpaceModel's, else none). The checks are the constructor's (DesignError).
        """
        from ..model import DEFAULT_SPEED_FLOOR_MPS, Normalization

        if isinstance(plant, StateSpaceModel):
            changes: dict[str, Any] = {}
            if g is not None:
                changes["g"] = g
            if normalization is not None:
                changes["normalization"] = normalization
            if speed_floor_mps is not None:
                changes["speed_floor_mps"] = speed_floor_mps
            model = plant.replace(**changes)
        else:
            model = StateSpaceModel.from_control(
                plant, g=g, normalization=Normalization.NONE if normalization is None else normalization,
                speed_floor_mps=DEFAULT_SPEED_FLOOR_MPS if speed_floor_mps is None else speed_floor_mps)
        return cls(kind=kind, model=model, k=np.atleast_2d(np.asarray(k, dtype=float)),
                   rudder_rate_limit_rad_s=rudder_rate_limit_rad_s, weights=weights, form=form,
                   provenance=dict(provenance or {}))

    @property
    def closed_loop_poles(self) -> FloatArray:
        """Eigenvalues of A - B K on the base model (the disturbance modes are not controllable: they are fed forward)."""
        return np.linalg.eigvals(self.model.a - self.model.b @ self.k)

    @property
    def n_estimates(self) -> int:
        """Length of x_hat: the model's states plus the disturbances."""
        return self.model.n_states + (0 if self.augmentation is None else self.augmentation.n_disturbances)

    def matrices(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(A_a, B_a, C_a, G_a, K_a) of the estimator and command (the base matrices without augmentation)."""
        m = self.model
        if self.augmentation is None:
            g = np.zeros((m.n_states, m.n_outputs)) if m.g is None else m.g
            return m.a, m.b, m.c, g, self.k
        return self.augmentation.matrices(m, self.k)

    def current_gain(self) -> FloatArray:
        """M = -A_a^-1 G_a of the current form (n_a, q)."""
        a_a, _, _, g_a, _ = self.matrices()
        gain: FloatArray = -np.linalg.solve(a_a, g_a)
        return gain

    def estimator_poles(self) -> FloatArray:
        """Eigenvalues of A_a + G_a C_a (both forms share them)."""
        a_a, _, c_a, g_a, _ = self.matrices()
        return np.linalg.eigvals(a_a + g_a @ c_a)


def controller_system(design: ControllerDesign) -> control.StateSpace:
    """The controller of `design` from y (q) to the unsaturated command u (1), as a discrete state-space system."""
    import control

    if not isinstance(design, ControllerDesign):
        raise TypeError(f"controller_system needs a ControllerDesign; found {type(design).__name__}")
    dt = design.model.dt_s
    if design.kind is ControllerKind.KINEMATIC_LQR:
        return control.ss(np.zeros((1, 1)), np.zeros((1, design.model.n_outputs)), np.zeros((1, 1)), -design.k, dt)
    a_a, b_a, c_a, g_a, k_a = design.matrices()
    d = design.model.d
    if design.form is EstimatorForm.PREDICTOR:
        # x+ = (A + G C) x + (B + G D) u - G y,  u = -K x
        a_c = a_a + g_a @ c_a - (b_a + g_a @ d) @ k_a
        return control.ss(a_c, -g_a, -k_a, np.zeros((1, c_a.shape[0])), dt)
    m_gain = design.current_gain()
    na = a_a.shape[0]
    alpha = 1.0 / (1.0 - float((k_a @ m_gain @ d)[0, 0]))
    f_x = -alpha * k_a @ (np.eye(na) - m_gain @ c_a)
    f_y = -alpha * k_a @ m_gain
    # x_post = (I - M C) x + M y - M D u;  x+ = A x_post + B u
    b_eff = b_a - a_a @ m_gain @ d
    a_c = a_a @ (np.eye(na) - m_gain @ c_a) + b_eff @ f_x
    b_c = a_a @ m_gain + b_eff @ f_y
    return control.ss(a_c, b_c, f_x, f_y, dt)


@dataclass(frozen=True)
class LqgStepResult:
    """One step: the command, whether it saturated, the next estimate, the innovation.

    `raw_rudder_rate_rad_s` is the command before saturation; `x_hat_filtered`
    the estimate the command used (x_hat(k|k-1) in the predictor form,
    x_hat(k|k) in the current form); `disturbances_frozen` says whether the
    disturbance estimates were held this step (a hold, or settling after one);
    `moved_rudder_rate_rad_s` is the rate the estimate propagated with (the
    command up to the stops, :func:`rudder_rate_moved`).
    """

    rudder_rate_rad_s: float
    saturated: bool
    x_hat_next: FloatArray
    innovation: FloatArray
    raw_rudder_rate_rad_s: float = 0.0
    x_hat_filtered: FloatArray | None = None
    disturbances_frozen: bool = False
    moved_rudder_rate_rad_s: float = 0.0


def rudder_rate_moved(design: ControllerDesign, rudder_rate_rad_s: float, rudder_angle_rad: float) -> float:
    """The rate (rad/s) that `rudder_rate_rad_s`, held one period from the measured `rudder_angle_rad`, moves
    the rudder: the command, clipped so that the angle stays within +-design.rudder_stop_rad (a command into a
    stop moves nothing; from beyond a stop, only a move back counts). A non-finite angle leaves the command."""
    if not math.isfinite(rudder_angle_rad):
        return rudder_rate_rad_s
    dt, stop = design.model.dt_s, design.rudder_stop_rad
    low = min(0.0, (-stop - rudder_angle_rad) / dt)
    high = max(0.0, (stop - rudder_angle_rad) / dt)
    return float(min(max(rudder_rate_rad_s, low), high))


def _clamp(design: ControllerDesign, x: FloatArray, prior: FloatArray | None = None) -> FloatArray:
    """x with the disturbance estimates within their limits and, given the prior, their per-step limits."""
    aug = design.augmentation
    if aug is None:
        return x
    n = design.model.n_states
    x = x.copy()
    x[n:] = aug.bound(x[n:], None if prior is None else prior[n:])
    return x


def propagate(design: ControllerDesign, x_prior: FloatArray, y: FloatArray, u: float, *, freeze: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(x_hat(k+1|k), x_hat used for the command, innovation) for a given command u at step k.

    x_prior is x_hat(k|k-1) (n_a,), y (q,) in the model's units. With `freeze`
    the disturbance estimates keep their prior value.
    """
    a_a, b_a, c_a, g_a, _ = design.matrices()
    n = design.model.n_states
    u_vec = np.array([u])
    innovation = y - (c_a @ x_prior + design.model.d @ u_vec)
    if design.form is EstimatorForm.PREDICTOR:
        x_next = a_a @ x_prior + b_a @ u_vec - g_a @ innovation                       # eq. 31
        if freeze:
            x_next[n:] = x_prior[n:]
        return _clamp(design, x_next, x_prior), x_prior, innovation
    if freeze:
        # base update alone, M_0 = -A^-1 G, so that the prior again obeys eq. 31 with d frozen
        x_post = x_prior.copy()
        x_post[:n] -= np.linalg.solve(design.model.a, g_a[:n]) @ innovation
    else:
        x_post = _clamp(design, x_prior + design.current_gain() @ innovation, x_prior)
    return a_a @ x_post + b_a @ u_vec, x_post, innovation


def lqg_step(design: ControllerDesign, x_hat: FloatArray, y: FloatArray, *, hold: bool = False) -> LqgStepResult:
    """One GNC step of the form the design says. x_hat = x_hat(k|k-1) (n_a,), y (q,) in the model's units.

    `hold` freezes the disturbance estimates for this step (the caller will
    not send the command: a hold, a clipped measurement). The estimate
    propagates with the rate that moves the rudder (:func:`rudder_rate_moved`
    from the measured angle y[2], rad).
    """
    model = design.model
    y = as_vector("y", y, model.n_outputs)
    limit = design.rudder_rate_limit_rad_s
    if design.kind is ControllerKind.KINEMATIC_LQR:
        raw = float(-(design.k @ y)[0])
        u = float(np.clip(raw, -limit, limit))
        return LqgStepResult(u, abs(raw) > limit, y.copy(), np.zeros(model.n_outputs), raw, y.copy(), False)
    x_hat = as_vector("x_hat", x_hat, design.n_estimates)
    _, _, c_a, _, k_a = design.matrices()
    if design.form is EstimatorForm.PREDICTOR:
        raw = float(-(k_a @ x_hat)[0])                                                  # eq. 30
    else:
        m_gain = design.current_gain()
        # u = -K_a (x + M (y - C_a x - D u))  =>  (1 - K_a M D) u = -K_a (x + M (y - C_a x))
        loop = 1.0 - float((k_a @ m_gain @ model.d)[0, 0])
        raw = float(-(k_a @ (x_hat + m_gain @ (y - c_a @ x_hat)))[0]) / loop
    u = float(np.clip(raw, -limit, limit))
    moved = rudder_rate_moved(design, u, float(y[RUDDER_OUTPUT]))
    x_next, x_used, innovation = propagate(design, x_hat, y, moved, freeze=hold)
    return LqgStepResult(u, abs(raw) > limit, x_next, innovation, raw, x_used, bool(hold), moved)


class LqgController:
    """Stateful wrapper of :func:`lqg_step`: reset, step, command_sent, predict.

    Per GNC step, by stamps: ``predict(u_sent)`` for each period without a
    valid fix, then ``step(y)``; when the command sent differs from the one
    returned (a hold, a turn, another limit), ``command_sent(u_sent)``.
    `x_hat` is always x_hat(k+1|k), the prior of the next step (n_a,).
    """

    def __init__(self, design: ControllerDesign) -> None:
        self.design = design
        self.x_hat = np.zeros(design.n_estimates)
        self.last: LqgStepResult | None = None
        self._pending: tuple[FloatArray, FloatArray, bool] | None = None
        self._calm_steps = self._settle_steps  # steps since the last hold or reset

    @property
    def _settle_steps(self) -> int:
        aug = self.design.augmentation
        return 0 if aug is None else aug.settle_steps

    def reset(self, *, keep: Iterable[str] = ()) -> None:
        """Zero the estimate; keep the disturbance estimates named in `keep` (e.g. "rudder_trim" across lines)."""
        aug = self.design.augmentation
        keep = set(keep)
        unknown = keep - set(aug.names if aug is not None else ())
        if unknown:
            raise ValueError(f"reset can keep only this controller's disturbances "
                             f"{list(aug.names) if aug else []}; found {sorted(unknown)}")
        x = np.zeros(self.design.n_estimates)
        if aug is not None:
            n = self.design.model.n_states
            for i, name in enumerate(aug.names):
                if name in keep:
                    x[n + i] = self.x_hat[n + i]
        self.x_hat = x
        self.last = None
        self._pending = None
        self._calm_steps = 0  # the base estimates restart from zero: the kept disturbances wait for them

    @property
    def disturbance_estimates(self) -> dict[str, float]:
        """Name -> current estimate in model units (rudder_trim rad; cross_track_drift Y-units per s)."""
        aug = self.design.augmentation
        if aug is None:
            return {}
        n = self.design.model.n_states
        return {name: float(self.x_hat[n + i]) for i, name in enumerate(aug.names)}

    def step(self, y: FloatArray, *, hold: bool = False) -> LqgStepResult:
        """One GNC step; the disturbance estimates also freeze for the augmentation's settle_steps after a
        held step or a reset (the base estimates re-converge first)."""
        prior = self.x_hat
        settling = self._calm_steps < self._settle_steps
        result = lqg_step(self.design, prior, y, hold=hold or settling)
        self._calm_steps = 0 if hold else self._calm_steps + 1
        self.x_hat = result.x_hat_next
        self.last = result
        self._pending = (prior, as_vector("y", y, self.design.model.n_outputs), result.disturbances_frozen)
        return result

    def command_sent(self, rudder_rate_rad_s: float, *, hold: bool | None = None) -> None:
        """Redo the last step's propagation with the command actually sent (after a hold, a turn, a clamp).

        `hold` (default: as the step decided) freezes the disturbance estimates.
        Idempotent; a no-op for the kinematic LQR.

        Raises
        ------
        LqgSequenceError
            Without a step since the last reset or predict.
        """
        if self.design.kind is ControllerKind.KINEMATIC_LQR:
            return
        if self._pending is None:
            raise LqgSequenceError("command_sent corrects the last step; found no step since the last reset or predict")
        u = float(rudder_rate_rad_s)
        if not math.isfinite(u):
            raise NonFiniteError(f"command_sent needs a finite command; found {u!r}")
        prior, y, frozen = self._pending
        moved = rudder_rate_moved(self.design, u, float(y[RUDDER_OUTPUT]))
        self.x_hat, _, _ = propagate(self.design, prior, y, moved, freeze=frozen if hold is None else bool(hold or frozen))

    def predict(self, rudder_rate_rad_s: float) -> None:
        """Advance the estimate one GNC period without a measurement: x_hat+ = A_a x_hat + B_a u.

        `rudder_rate_rad_s` is the command that was actually sent for the
        missing sample. The disturbance estimates stay as they are (bounded).
        The kinematic LQR has no estimator: nothing to do.
        """
        if self.design.kind is ControllerKind.KINEMATIC_LQR:
            return
        a_a, b_a, _, _, _ = self.design.matrices()
        self.x_hat = a_a @ self.x_hat + b_a @ np.array([float(rudder_rate_rad_s)])
        self._pending = None


def design_controller(
    model: StateSpaceModel,
    *,
    cross_track_max: float,
    rudder_rate_max_rad_s: float,
    rudder_rate_limit_rad_s: float | None = None,
    azimuth_max: float = float("inf"),
    rudder_angle_max: float = float("inf"),
    kind: ControllerKind = ControllerKind.LQG,
    form: EstimatorForm = EstimatorForm.PREDICTOR,
    disturbances: DisturbanceSpec | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> ControllerDesign:
    """LQR by Bryson's rule on the first three outputs (cross-track, azimuth, rudder), eq. (29).

    The maxima are in the model's output units (for an EXACT-normalized model
    the cross-track maximum is y_max / V^2 at the design speed). `form` and
    `disturbances` (LQG only) choose the estimator form and the disturbance
    states (:func:`.disturbance.augment`); the defaults are the paper's
    controller.
    """
    if model.n_outputs != 3:
        raise ShapeError(f"the line-tracking design needs 3 outputs (Y, psi, delta); the model has {model.n_outputs}")
    weights = BrysonWeights((cross_track_max, azimuth_max, rudder_angle_max), (rudder_rate_max_rad_s,))
    lqr = design_lqr(model, weights)
    augmentation = None
    if disturbances is not None and ControllerKind(kind) is ControllerKind.LQG:
        augmentation = augment(model, lqr.k, disturbances)
    return ControllerDesign(
        kind=kind, model=model, k=lqr.k,
        rudder_rate_limit_rad_s=rudder_rate_max_rad_s if rudder_rate_limit_rad_s is None else rudder_rate_limit_rad_s,
        weights=weights, provenance=dict(provenance or {}), form=form, augmentation=augmentation,
    )


def save_controller(path: str | os.PathLike[str], design: ControllerDesign) -> Path:
    """Write the controller file (version 2): kind, form, K, limit, weights, augmentation and the whole model."""
    content: dict[str, Any] = {
        "controller": {
            "kind": design.kind.name.lower(),
            "form": design.form.value,
            "k": design.k.tolist(),
            "rudder_rate_limit_rad_s": design.rudder_rate_limit_rad_s,
            "rudder_stop_rad": design.rudder_stop_rad,
            "weights": None if design.weights is None else {
                "output_max": list(design.weights.output_max),
                "input_max": list(design.weights.input_max),
            },
            "closed_loop_poles": [[float(p.real), float(p.imag)] for p in design.closed_loop_poles],
            "augmentation": None if design.augmentation is None else design.augmentation.to_dict(),
        },
        "model": design.model.to_dict(),
        "provenance": yaml_safe({**design.model.provenance, **design.provenance}),
    }
    return write_versioned_yaml(path, content, file_format=CONTROLLER_FILE_FORMAT, version=CONTROLLER_FILE_VERSION)


def _read(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The file's mapping, for any readable version; the error names the versions accepted."""
    try:
        return read_versioned_yaml(path, file_format=CONTROLLER_FILE_FORMAT, version=CONTROLLER_FILE_VERSION)
    except ModelFileError as newest:
        if "version" not in str(newest):
            raise
        for version in _READABLE_VERSIONS[1:]:
            try:
                return read_versioned_yaml(path, file_format=CONTROLLER_FILE_FORMAT, version=version)
            except ModelFileError:
                continue
        accepted = " or ".join(map(str, sorted(_READABLE_VERSIONS)))
        raise ModelFileError(str(newest).replace(f"version {CONTROLLER_FILE_VERSION};", f"version {accepted};")) from newest


def _weights(path: str | os.PathLike[str], w: Any, model: StateSpaceModel) -> BrysonWeights | None:
    """The file's Bryson weights (None when absent); WeightsError naming the key and what was expected."""
    if w is None:
        return None
    expected = (f"'weights' must be a mapping with output_max ({model.n_outputs} positive numbers, .inf for no cost, "
                f"one per output) and input_max ({model.n_inputs} finite positive numbers)")
    if not isinstance(w, Mapping):
        raise WeightsError(f"{path}: {expected}; found {type(w).__name__} {w!r}")
    missing = [k for k in ("output_max", "input_max") if k not in w]
    unknown = sorted(str(k) for k in w if k not in ("output_max", "input_max"))
    if missing or unknown:
        found = (f"missing {', '.join(missing)}" if missing else "") + ("; " if missing and unknown else "") + \
            (f"unknown keys {', '.join(unknown)}" if unknown else "")
        raise WeightsError(f"{path}: {expected}; found {found}")
    values = {}
    for key, size, finite in (("output_max", model.n_outputs, False), ("input_max", model.n_inputs, True)):
        v = w[key]
        good = isinstance(v, list) and len(v) == size and all(
            not isinstance(x, bool) and isinstance(x, (int, float)) and x > 0 and not math.isnan(x)
            and (math.isfinite(x) or not finite) for x in v)
        if not good:
            raise WeightsError(f"{path}: {expected}; found weights.{key} = {v!r}")
        values[key] = tuple(float(x) for x in v)
    try:
        return BrysonWeights(values["output_max"], values["input_max"])
    except DesignError as exc:
        raise WeightsError(f"{path}: {expected}; {exc}") from exc


def _rate_limit(path: str | os.PathLike[str], value: Any) -> float:
    """The file's rudder-rate limit, rad/s; RateLimitError unless 0 < limit <= the actuator's."""
    limit = require_number(path, "rudder_rate_limit_rad_s", value, positive=True, error=RateLimitError)
    if limit > ACTUATOR_RUDDER_RATE_LIMIT_RAD_S:
        raise RateLimitError(f"{path}: rudder_rate_limit_rad_s must be at most the actuator's "
                             f"{ACTUATOR_RUDDER_RATE_LIMIT_RAD_S} rad/s ({math.degrees(ACTUATOR_RUDDER_RATE_LIMIT_RAD_S):.1f} "
                             f"deg/s, the CAN database's RudderCommand range); found {value!r}")
    return limit


def load_controller(path: str | os.PathLike[str], *, period_s: float | None = GNC_PERIOD_S) -> ControllerDesign:
    """Read and check a controller file (version 1 or 2); ModelFileError names the file and the failed check.

    Checks: the size (before parsing), format and version, the model's checks
    (:func:`.statespace.load_model`: the sample time is the GNC period
    `period_s`, a finite positive speed floor), K's shape and finiteness, a
    positive limit within the actuator's, the rudder's stops (files without
    them read ACTUATOR_RUDDER_STOP_RAD), the weights, the form, the
    augmentation's shapes, and stable A - B K and estimator A_a + G_a C_a.

    Raises
    ------
    ModelFileError
        Or its subclasses FileTooLargeError, SampleTimeError, SpeedFloorError,
        WeightsError, RateLimitError.
    """
    data = _read(path)
    require_keys(path, "file", data, ("controller", "model"))
    section = require_keys(path, "controller", data["controller"], ("kind", "k", "rudder_rate_limit_rad_s"))
    model = StateSpaceModel.from_dict(data["model"], source=str(path), period_s=period_s)
    provenance = data.get("provenance") or {}
    if not isinstance(provenance, Mapping):
        raise ModelFileError(f"{path}: 'provenance' must be a mapping; found {type(provenance).__name__}")
    model = model.replace(provenance=provenance)
    require_matrix_size(path, "k", section["k"])
    limit = _rate_limit(path, section["rudder_rate_limit_rad_s"])
    try:
        kind = ControllerKind[str(section["kind"]).upper()]
    except KeyError as exc:
        raise ModelFileError(f"{path}: controller kind must be lqg or kinematic_lqr; found {section['kind']!r}") from exc
    try:
        form = EstimatorForm(section.get("form") or EstimatorForm.PREDICTOR.value)
    except ValueError as exc:
        raise ModelFileError(f"{path}: controller form must be predictor or current; found {section.get('form')!r}") from exc
    weights = _weights(path, section.get("weights"), model)
    augmentation = None
    if section.get("augmentation") is not None:
        augmentation = Augmentation.from_dict(section["augmentation"], source=str(path))
    try:
        design = ControllerDesign(
            kind=kind, model=model, k=section["k"], rudder_rate_limit_rad_s=limit, weights=weights,
            form=form, augmentation=augmentation,
            rudder_stop_rad=section.get("rudder_stop_rad", ACTUATOR_RUDDER_STOP_RAD),
        )
    except (DesignError, ShapeError, NonFiniteError, ValueError, TypeError) as exc:
        raise ModelFileError(f"{path}: invalid controller: {exc}") from exc
    if not is_stable(design.closed_loop_poles, dt_s=model.dt_s):
        radius = float(np.max(np.abs(design.closed_loop_poles)))
        raise ModelFileError(f"{path}: the closed loop A - B K is not stable (spectral radius {radius:.4f})")
    if kind is ControllerKind.LQG and not is_stable(design.estimator_poles(), dt_s=model.dt_s):
        radius = float(np.max(np.abs(design.estimator_poles())))
        raise ModelFileError(f"{path}: the estimator A_a + G_a C_a is not stable (spectral radius {radius:.4f})")
    return design
