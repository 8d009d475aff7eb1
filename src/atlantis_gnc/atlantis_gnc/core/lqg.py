"""The LQG line-tracking controller of section 6.1 (eq. 30-31), and the controller file.

Each GNC step, with y(k) the speed-normalized measured outputs:

    u(k)       = sat(-K x_hat(k))                                  (eq. 30)
    x_hat(k+1) = (A + G C) x_hat(k) + (B + G D) u(k) - G y(k)      (eq. 31)

The saturated command propagates the estimator, so the estimate stays
consistent with what the rudder was told. The same step runs the full-state
kinematic LQR (eq. 22-25) for comparison: there x_hat is the measurement.
"""

from __future__ import annotations

import enum
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .errors import DesignError, ModelFileError, ShapeError
from .files import read_versioned_yaml, require_keys, write_versioned_yaml, yaml_safe
from .lqr import BrysonWeights, design_lqr, is_stable
from .shapes import FloatArray, as_matrix, as_vector
from .statespace import StateSpaceModel

__all__ = [
    "ControllerKind",
    "ControllerDesign",
    "LqgStepResult",
    "LqgController",
    "lqg_step",
    "TrackErrorValues",
    "measurement",
    "design_controller",
    "save_controller",
    "load_controller",
    "CONTROLLER_FILE_FORMAT",
    "CONTROLLER_FILE_VERSION",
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
CONTROLLER_FILE_VERSION = 1


class ControllerKind(enum.IntEnum):
    """Values match atlantis_msgs/ControllerState.kind."""

    LQG = 0
    KINEMATIC_LQR = 1


@dataclass(frozen=True)
class ControllerDesign:
    """A model, its LQR gain K (m, n) and the rudder-rate limit (rad/s).

    For LQG the model carries the observer gain G. For the kinematic LQR the
    model's outputs are its states (C = I) and no estimator runs.
    """

    kind: ControllerKind
    model: StateSpaceModel
    k: FloatArray
    rudder_rate_limit_rad_s: float
    weights: BrysonWeights | None = None
    provenance: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", ControllerKind(self.kind))
        object.__setattr__(self, "k", as_matrix("K", self.k, (self.model.n_inputs, self.model.n_states)))
        object.__setattr__(self, "provenance", dict(self.provenance))
        if not self.model.is_discrete:
            raise DesignError("the controller runs at the GNC period: its model must be discrete (dt_s > 0)")
        if not (np.isfinite(self.rudder_rate_limit_rad_s) and self.rudder_rate_limit_rad_s > 0):
            raise DesignError(f"rudder_rate_limit_rad_s must be positive; found {self.rudder_rate_limit_rad_s!r}")
        if self.kind is ControllerKind.LQG:
            if self.model.g is None:
                raise DesignError("an LQG design needs a model with an observer gain G")
            if not self.model.is_observer_stable():
                raise DesignError("an LQG design needs A + G C stable")
        elif not np.allclose(self.model.c, np.eye(self.model.n_states)) or self.model.n_outputs != self.model.n_states:
            raise DesignError("a kinematic LQR needs every state measured (C = I)")

    @property
    def closed_loop_poles(self) -> FloatArray:
        return np.linalg.eigvals(self.model.a - self.model.b @ self.k)


@dataclass(frozen=True)
class LqgStepResult:
    """One step: the command, whether it saturated, the next estimate, the innovation."""

    rudder_rate_rad_s: float
    saturated: bool
    x_hat_next: FloatArray
    innovation: FloatArray


def lqg_step(design: ControllerDesign, x_hat: FloatArray, y: FloatArray) -> LqgStepResult:
    """Eq. (30)-(31) for one sample. x_hat (n,), y (q,) in the model's units."""
    model = design.model
    y = as_vector("y", y, model.n_outputs)
    limit = design.rudder_rate_limit_rad_s
    if design.kind is ControllerKind.KINEMATIC_LQR:
        raw = float(-(design.k @ y)[0])
        u = float(np.clip(raw, -limit, limit))
        return LqgStepResult(u, abs(raw) > limit, y.copy(), np.zeros(model.n_outputs))
    x_hat = as_vector("x_hat", x_hat, model.n_states)
    g = np.asarray(model.g)  # present: checked on construction
    raw = float(-(design.k @ x_hat)[0])                                   # eq. 30
    u = float(np.clip(raw, -limit, limit))
    u_vec = np.array([u])
    innovation = y - (model.c @ x_hat + model.d @ u_vec)
    x_next = model.a @ x_hat + model.b @ u_vec - g @ innovation           # eq. 31
    return LqgStepResult(u, abs(raw) > limit, x_next, innovation)


class LqgController:
    """Stateful wrapper of :func:`lqg_step` with reset; keeps the last innovation."""

    def __init__(self, design: ControllerDesign) -> None:
        self.design = design
        self.x_hat = np.zeros(design.model.n_states)
        self.last: LqgStepResult | None = None

    def reset(self) -> None:
        self.x_hat = np.zeros(self.design.model.n_states)
        self.last = None

    def step(self, y: FloatArray) -> LqgStepResult:
        result = lqg_step(self.design, self.x_hat, y)
        self.x_hat = result.x_hat_next
        self.last = result
        return result

    def predict(self, rudder_rate_rad_s: float) -> None:
        """Advance the estimate one GNC period without a measurement: x_hat+ = A x_hat + B u.

        `rudder_rate_rad_s` is the command that was actually sent for the
        missing sample. The kinematic LQR has no estimator: nothing to do.
        """
        if self.design.kind is ControllerKind.KINEMATIC_LQR:
            return
        model = self.design.model
        self.x_hat = model.a @ self.x_hat + model.b @ np.array([float(rudder_rate_rad_s)])


def design_controller(
    model: StateSpaceModel,
    *,
    cross_track_max: float,
    rudder_rate_max_rad_s: float,
    rudder_rate_limit_rad_s: float | None = None,
    azimuth_max: float = float("inf"),
    rudder_angle_max: float = float("inf"),
    kind: ControllerKind = ControllerKind.LQG,
    provenance: Mapping[str, Any] | None = None,
) -> ControllerDesign:
    """LQR by Bryson's rule on the first three outputs (cross-track, azimuth, rudder), eq. (29).

    The maxima are in the model's output units (for an EXACT-normalized model
    the cross-track maximum is y_max / V^2 at the design speed).
    """
    if model.n_outputs != 3:
        raise ShapeError(f"the line-tracking design needs 3 outputs (Y, psi, delta); the model has {model.n_outputs}")
    weights = BrysonWeights((cross_track_max, azimuth_max, rudder_angle_max), (rudder_rate_max_rad_s,))
    lqr = design_lqr(model, weights)
    return ControllerDesign(
        kind=kind, model=model, k=lqr.k,
        rudder_rate_limit_rad_s=rudder_rate_max_rad_s if rudder_rate_limit_rad_s is None else rudder_rate_limit_rad_s,
        weights=weights, provenance=dict(provenance or {}),
    )


def save_controller(path: str | os.PathLike[str], design: ControllerDesign) -> Path:
    """Write the controller file: kind, K, limit, weights and the whole model."""
    content: dict[str, Any] = {
        "controller": {
            "kind": design.kind.name.lower(),
            "k": design.k.tolist(),
            "rudder_rate_limit_rad_s": design.rudder_rate_limit_rad_s,
            "weights": None if design.weights is None else {
                "output_max": list(design.weights.output_max),
                "input_max": list(design.weights.input_max),
            },
            "closed_loop_poles": [[float(p.real), float(p.imag)] for p in design.closed_loop_poles],
        },
        "model": design.model.to_dict(),
        "provenance": yaml_safe({**design.model.provenance, **design.provenance}),
    }
    return write_versioned_yaml(path, content, file_format=CONTROLLER_FILE_FORMAT, version=CONTROLLER_FILE_VERSION)


def load_controller(path: str | os.PathLike[str]) -> ControllerDesign:
    """Read and check a controller file; ModelFileError names the file and the failed check.

    Checks: format and version, the model's checks (:func:`.statespace.load_model`),
    K's shape and finiteness, a positive limit, and a stable closed loop A - B K.
    """
    data = read_versioned_yaml(path, file_format=CONTROLLER_FILE_FORMAT, version=CONTROLLER_FILE_VERSION)
    require_keys(path, "file", data, ("controller", "model"))
    section = require_keys(path, "controller", data["controller"], ("kind", "k", "rudder_rate_limit_rad_s"))
    model = StateSpaceModel.from_dict(data["model"], source=str(path)).replace(provenance=data.get("provenance") or {})
    try:
        kind = ControllerKind[str(section["kind"]).upper()]
    except KeyError as exc:
        raise ModelFileError(f"{path}: controller kind must be lqg or kinematic_lqr; found {section['kind']!r}") from exc
    weights = None
    if section.get("weights"):
        w = section["weights"]
        weights = BrysonWeights(tuple(float(v) for v in w["output_max"]), tuple(float(v) for v in w["input_max"]))
    try:
        design = ControllerDesign(
            kind=kind, model=model, k=section["k"],
            rudder_rate_limit_rad_s=float(section["rudder_rate_limit_rad_s"]), weights=weights,
        )
    except (DesignError, ShapeError, ValueError, TypeError) as exc:
        raise ModelFileError(f"{path}: invalid controller: {exc}") from exc
    if not is_stable(design.closed_loop_poles, dt_s=model.dt_s):
        radius = float(np.max(np.abs(design.closed_loop_poles)))
        raise ModelFileError(f"{path}: the closed loop A - B K is not stable (spectral radius {radius:.4f})")
    return design
