"""Validation of an identified model on held-out records (paper Fig. 8-9).

Open loop: the model is driven by the recorded input from an initial state
fitted by least squares to the record (the rest is pure simulation). With its
observer: the one-step predictions of x_hat(k+1) = (A + G C) x_hat + (B + G D) u - G y.
Errors are reported per output in the model's units and, for speed-normalized
models, in physical units (m, rad) using the record's speeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ShapeError
from .records import IoRecord
from .shapes import FloatArray
from .statespace import StateSpaceModel

__all__ = ["ValidationResult", "simulate", "simulate_observer", "validate", "fit_percent", "physical_outputs"]


@dataclass(frozen=True)
class ValidationResult:
    """Predictions and errors of one record.

    y_open_loop, y_observer : (N, q) predicted outputs (model units).
    error_std_open_loop, error_std_observer : (q,) std of y - y_hat, physical units.
    fit_open_loop, fit_observer : (q,) 100 (1 - |y - y_hat| / |y - mean y|), percent.
    """

    record_name: str
    y_open_loop: FloatArray
    y_observer: FloatArray
    error_std_open_loop: FloatArray
    error_std_observer: FloatArray
    fit_open_loop: FloatArray
    fit_observer: FloatArray
    physical_units: tuple[str, ...]


def simulate(model: StateSpaceModel, u: FloatArray, x0: FloatArray | None = None) -> FloatArray:
    """y(k) for k = 0..N-1 of the discrete `model` driven by u (N, m) from x0."""
    u = _inputs(model, u)
    x = np.zeros(model.n_states) if x0 is None else np.asarray(x0, dtype=float)
    y = np.empty((u.shape[0], model.n_outputs))
    for k in range(u.shape[0]):
        y[k] = model.c @ x + model.d @ u[k]
        x = model.a @ x + model.b @ u[k]
    return y


def simulate_observer(model: StateSpaceModel, u: FloatArray, y: FloatArray) -> FloatArray:
    """One-step-ahead predictions C x_hat(k) + D u(k) of the observer (eq. 12)."""
    if model.g is None:
        raise ValueError("the model has no observer gain G")
    u = _inputs(model, u)
    a_bar = model.a + model.g @ model.c
    b_bar = model.b + model.g @ model.d
    x = np.zeros(model.n_states)
    out = np.empty((u.shape[0], model.n_outputs))
    for k in range(u.shape[0]):
        out[k] = model.c @ x + model.d @ u[k]
        x = a_bar @ x + b_bar @ u[k] - model.g @ y[k]
    return out


def fit_initial_state(model: StateSpaceModel, u: FloatArray, y: FloatArray) -> FloatArray:
    """x0 minimizing |y - (O x0 + forced response)| over the record."""
    forced = simulate(model, u)
    n, q = model.n_states, model.n_outputs
    obs = np.empty((u.shape[0] * q, n))
    ak = np.eye(n)
    for k in range(u.shape[0]):
        obs[k * q:(k + 1) * q] = model.c @ ak
        ak = model.a @ ak
    x0: FloatArray = np.linalg.lstsq(obs, (y - forced).reshape(-1), rcond=None)[0]
    return x0


def fit_percent(y: FloatArray, y_hat: FloatArray) -> FloatArray:
    """Normalized fit per output, percent (100 is perfect, 0 is the mean)."""
    spread = np.linalg.norm(y - y.mean(axis=0), axis=0)
    fit: FloatArray = 100.0 * (1.0 - np.linalg.norm(y - y_hat, axis=0) / np.where(spread > 0, spread, np.inf))
    return fit


def validate(model: StateSpaceModel, record: IoRecord) -> ValidationResult:
    """Open-loop and observer reconstruction of `record` by `model`."""
    if record.n_outputs != model.n_outputs or record.n_inputs != model.n_inputs:
        raise ShapeError(
            f"record {record.name!r} has {record.n_inputs} inputs and {record.n_outputs} outputs; "
            f"the model needs {model.n_inputs} and {model.n_outputs}"
        )
    x0 = fit_initial_state(model, record.u, record.y)
    y_ol = simulate(model, record.u, x0)
    y_obs = simulate_observer(model, record.u, record.y)
    physical, units = physical_outputs(model, record, record.y)
    ol, _ = physical_outputs(model, record, y_ol)
    ob, _ = physical_outputs(model, record, y_obs)
    return ValidationResult(
        record_name=record.name,
        y_open_loop=y_ol,
        y_observer=y_obs,
        error_std_open_loop=(physical - ol).std(axis=0),
        error_std_observer=(physical - ob).std(axis=0),
        fit_open_loop=fit_percent(physical, ol),
        fit_observer=fit_percent(physical, ob),
        physical_units=units,
    )


def physical_outputs(model: StateSpaceModel, record: IoRecord, y: FloatArray) -> tuple[FloatArray, tuple[str, ...]]:
    """Undo the speed normalization of the first two outputs (cross-track, azimuth)."""
    if model.normalization == 0 or record.speed_mps.size == 0 or model.n_outputs < 2:
        return y, model.output_units
    out = y.copy()
    out[:, 0], out[:, 1] = model.speed_normalization.denormalize(y[:, 0], y[:, 1], record.speed_mps)
    return out, ("m", "rad") + model.output_units[2:]


def _inputs(model: StateSpaceModel, u: FloatArray) -> FloatArray:
    u = np.asarray(u, dtype=float)
    u = u[:, None] if u.ndim == 1 else u
    if u.ndim != 2 or u.shape[1] != model.n_inputs:
        raise ShapeError(f"u must have shape (N, {model.n_inputs}); found {u.shape}")
    return u
