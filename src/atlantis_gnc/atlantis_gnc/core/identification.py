"""The identification pipeline of the paper: records -> OKID -> ERA(/DC) -> A, B, C, D, G.

See :mod:`.okid` (eq. 12-21) and :mod:`.era`. ERA(/DC) realizes A, B, C from the
system Markov parameters C A^(k-1) B; the observer gain G then follows from
the observer-gain Markov parameters C A^(k-1) G by least squares on the
observability matrix of (A, C), so it shares their coordinates (Juang).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from .era import Realization, RealizationMethod, era, markov_count_needed
from .errors import IdentificationError, OrderError
from .normalization import Normalization
from .okid import (
    ObserverMarkovParameters,
    observer_gain_markov_parameters,
    observer_markov_parameters,
    system_markov_parameters,
)
from .records import IoRecord
from .shapes import FloatArray
from .statespace import StateSpaceModel

__all__ = ["IdentificationResult", "identify", "observer_gain", "observability_matrix", "PAPER_OBSERVER_ORDER"]

PAPER_OBSERVER_ORDER = 80
"""The observer order p used in the paper."""


@dataclass(frozen=True)
class IdentificationResult:
    """Everything OKID/ERA produced, for the model file and the order plot."""

    model: StateSpaceModel
    realization: Realization
    observer_markov: ObserverMarkovParameters
    system_markov: FloatArray
    observer_gain_markov: FloatArray
    p: int

    @property
    def hankel_singular_values(self) -> FloatArray:
        return self.realization.hankel_singular_values


def identify(
    records: Sequence[IoRecord],
    *,
    p: int = PAPER_OBSERVER_ORDER,
    order: int | None = None,
    method: RealizationMethod | str = RealizationMethod.ERA_DC,
    alpha: int | None = None,
    beta: int | None = None,
    xi: int = 2,
    normalization: Normalization = Normalization.NONE,
    speed_floor_mps: float = 1.0,
    input_names: Sequence[str] = (),
    output_names: Sequence[str] = (),
    input_units: Sequence[str] = (),
    output_units: Sequence[str] = (),
    provenance: Mapping[str, Any] | None = None,
) -> IdentificationResult:
    """Identify a discrete model and its observer gain from `records`.

    Parameters
    ----------
    records : identification passes, each (N_i, m) inputs and (N_i, q) outputs.
    p : observer order (number of observer Markov parameters; the paper: 80).
    order : model order n, or None to take it from the Hankel singular values.
    method : ERA or ERA/DC (default).
    alpha, beta : block rows and columns of the Hankel matrix.
    xi : ERA/DC correlation blocks.

    alpha and beta default to max(10, p // 2) each, which keeps the Hankel
    matrix within the Markov parameters the recursions give reliably.

    Raises
    ------
    InsufficientDataError, RankDeficientError, NonFiniteError, ShapeError
        From OKID, for records that cannot identify anything.
    OrderError
        An order the Hankel matrix cannot support.
    IdentificationError
        When the realized observer A + G C is not stable.
    """
    method = RealizationMethod(method)
    alpha = max(10, p // 2) if alpha is None else int(alpha)
    beta = max(10, p // 2) if beta is None else int(beta)
    if alpha < 1 or beta < 1:
        raise OrderError(f"alpha and beta must be >= 1; found {alpha}, {beta}")
    obs = observer_markov_parameters(records, p=p)
    count = markov_count_needed(alpha, beta, xi, method) + 1
    sys_markov = system_markov_parameters(obs, count)
    gain_markov = observer_gain_markov_parameters(obs, count)
    realization = era(sys_markov[1:], order=order, alpha=alpha, beta=beta, method=method, xi=xi)
    b = realization.b
    g, gain_source = observer_gain(realization.a, realization.c, gain_markov[1:alpha + 1], obs.residual_std)
    dt = records[0].dt_s
    n = realization.a.shape[0]
    model = StateSpaceModel(
        a=realization.a, b=b, c=realization.c, d=obs.d, g=g, dt_s=dt,
        state_names=tuple(f"x{i + 1}" for i in range(n)),
        input_names=tuple(input_names), output_names=tuple(output_names),
        input_units=tuple(input_units), output_units=tuple(output_units),
        normalization=normalization, speed_floor_mps=speed_floor_mps,
        hankel_singular_values=tuple(realization.hankel_singular_values[: max(3 * n, 12)]),
        provenance={
            "method": method.value, "observer_order_p": p, "alpha": alpha, "beta": beta, "xi": xi,
            "observer_gain": gain_source, "records": [r.name for r in records], "samples": int(sum(r.n_samples for r in records)),
            **(provenance or {}),
        },
    )
    if not model.is_observer_stable():
        radius = float(np.max(np.abs(model.observer_poles())))
        raise IdentificationError(
            f"the identified observer A + G C is not stable (spectral radius {radius:.4f}) at order {n}; "
            "try another order, a larger p or more data"
        )
    return IdentificationResult(model, realization, obs, sys_markov, gain_markov, p)


def observability_matrix(a: FloatArray, c: FloatArray, blocks: int) -> FloatArray:
    """[C; C A; ...; C A^(blocks-1)], shape (blocks q, n)."""
    rows = [c]
    for _ in range(blocks - 1):
        rows.append(rows[-1] @ a)
    return np.vstack(rows)


def observer_gain(
    a: FloatArray, c: FloatArray, gain_markov: FloatArray, residual_std: FloatArray
) -> tuple[FloatArray, str]:
    """G from Y_k^o = C A^(k-1) G, k = 1..alpha, by least squares (Juang).

    gain_markov : (alpha, q, q), the observer-gain Markov parameters from k = 1.

    Returns (G, source). With noisy data the OKID observer tends to the Kalman
    filter and G makes A + G C stable (source "okid"). With (nearly) noise-free
    data the observer Markov parameters are not unique and their projection on
    n states can be unstable; then G is the steady-state Kalman gain of (A, C)
    with unit process noise and the OKID residual variance as measurement noise
    (source "kalman"), so that the returned observer is always stable.
    """
    alpha, q, _ = gain_markov.shape
    observability = observability_matrix(a, c, alpha)
    g = np.linalg.lstsq(observability, gain_markov.reshape(alpha * q, q), rcond=None)[0]
    if np.all(np.abs(np.linalg.eigvals(a + g @ c)) < 1.0):
        return g, "okid"
    n = a.shape[0]
    floor = 1e-9 * max(float(np.max(np.abs(c))), 1.0) ** 2
    measurement = np.diag(np.maximum(np.asarray(residual_std, dtype=float) ** 2, floor))
    try:
        p_cov = scipy.linalg.solve_discrete_are(a.T, c.T, np.eye(n), measurement)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise IdentificationError(f"no stable observer gain for the identified (A, C): {exc}") from exc
    kalman = p_cov @ c.T @ np.linalg.inv(c @ p_cov @ c.T + measurement)
    return -a @ kalman, "kalman"
