"""OKID: Observer/Kalman filter IDentification (paper section 2, eq. 12-21).

With an observer x(k+1) = (A + G C) x + (B + G D) u - G y, the output is

    y(k) = D u(k) + sum_{i=1..p} Ybar_i v(k-i) + C Abar^p x(k-p),
    v = [u; y],  Abar = A + G C,  Ybar_i = [C Abar^(i-1) (B + G D), -C Abar^(i-1) G],

and for p large enough Abar^p ~ 0 (eq. 17-20). Stacking every k >= p of every
record gives the least-squares problem of eq. (21), Y = Ybar V, whose solution
are the observer Markov parameters. Records are stacked column-wise, never
stitched into one series: each record contributes only the rows whose p past
samples lie inside it.

From the observer Markov parameters, Juang's recursions give the system Markov
parameters Y_k = C A^(k-1) B and the observer-gain Markov parameters
Y_k^o = C A^(k-1) G, k >= 1, for as many k as asked.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InsufficientDataError, NonFiniteError, RankDeficientError, ShapeError
from .records import IoRecord
from .shapes import FloatArray

__all__ = [
    "ObserverMarkovParameters",
    "observer_markov_parameters",
    "system_markov_parameters",
    "observer_gain_markov_parameters",
]


@dataclass(frozen=True)
class ObserverMarkovParameters:
    """Solution of eq. (21).

    d : (q, m) direct term D.
    h_input : (p, q, m) C Abar^(i-1) (B + G D), i = 1..p.
    h_output : (p, q, q) -C Abar^(i-1) G, i = 1..p.
    residual_std : (q,) standard deviation of the regression residual per output.
    n_rows : number of regression rows (samples used).
    """

    d: FloatArray
    h_input: FloatArray
    h_output: FloatArray
    residual_std: FloatArray
    n_rows: int

    @property
    def p(self) -> int:
        return int(self.h_input.shape[0])


def _validate(records: Sequence[IoRecord], p: int) -> tuple[int, int]:
    if not records:
        raise InsufficientDataError("OKID needs at least one record; found none")
    if not isinstance(p, (int, np.integer)) or p < 1:
        raise ValueError(f"the observer order p must be an integer >= 1; found {p!r}")
    m, q = records[0].n_inputs, records[0].n_outputs
    dt = records[0].dt_s
    for r in records:
        if (r.n_inputs, r.n_outputs) != (m, q):
            raise ShapeError(
                f"every record needs {m} inputs and {q} outputs like the first; record {r.name!r} has "
                f"{r.n_inputs} and {r.n_outputs}"
            )
        if not np.isclose(r.dt_s, dt):
            raise ShapeError(f"every record needs the sample time {dt} s of the first; record {r.name!r} has {r.dt_s} s")
        for label, array in (("u", r.u), ("y", r.y)):
            if not np.all(np.isfinite(array)):
                k = int(np.argwhere(~np.isfinite(array))[0][0])
                raise NonFiniteError(f"record {r.name!r}: {label} has a NaN or infinite sample at k = {k}")
    rows = sum(max(r.n_samples - p, 0) for r in records)
    unknowns = m + p * (m + q)
    if rows < unknowns:
        longest = max(r.n_samples for r in records)
        raise InsufficientDataError(
            f"OKID with p = {p} has {unknowns} unknowns per output and needs at least that many samples past "
            f"the first p of each record; the records give {rows} (longest record {longest} samples)"
        )
    return m, q


def _regressor(record: IoRecord, p: int) -> tuple[FloatArray, FloatArray]:
    """Rows [u(k), v(k-1), ..., v(k-p)] and targets y(k), k = p..N-1 (eq. 19-20)."""
    u, y = record.u, record.y
    n = record.n_samples
    m, q = u.shape[1], y.shape[1]
    v = np.hstack([u, y])
    rows = n - p
    phi = np.empty((rows, m + p * (m + q)))
    phi[:, :m] = u[p:]
    for i in range(1, p + 1):
        start = m + (i - 1) * (m + q)
        phi[:, start:start + m + q] = v[p - i:n - i]
    return phi, y[p:]


def observer_markov_parameters(records: Sequence[IoRecord], *, p: int, rcond: float | None = None) -> ObserverMarkovParameters:
    """Solve eq. (21) by least squares over all `records` with observer order `p`.

    Raises
    ------
    InsufficientDataError
        Fewer regression rows than unknowns.
    RankDeficientError
        The input part of the regressor is rank deficient: the input does not
        excite the system enough for p past samples.
    NonFiniteError, ShapeError
        NaN/inf samples, or records of different widths or sample times.
    """
    m, q = _validate(records, p)
    blocks = [_regressor(r, p) for r in records if r.n_samples > p]
    phi = np.vstack([b[0] for b in blocks])
    target = np.vstack([b[1] for b in blocks])
    input_cols = np.r_[np.arange(m), [m + (i - 1) * (m + q) + j for i in range(1, p + 1) for j in range(m)]]
    _check_excitation(phi[:, input_cols], p)
    scale = np.maximum(np.sqrt(np.mean(phi**2, axis=0)), np.finfo(float).tiny)
    solution, *_ = np.linalg.lstsq(phi / scale, target, rcond=rcond)
    theta = (solution / scale[:, None]).T
    residual = target - phi @ theta.T
    d = theta[:, :m]
    blocks_h = theta[:, m:].reshape(q, p, m + q).transpose(1, 0, 2)
    return ObserverMarkovParameters(
        d=d,
        h_input=np.ascontiguousarray(blocks_h[:, :, :m]),
        h_output=np.ascontiguousarray(blocks_h[:, :, m:]),
        residual_std=residual.std(axis=0),
        n_rows=int(phi.shape[0]),
    )


def _check_excitation(input_part: FloatArray, p: int) -> None:
    s = np.linalg.svd(input_part, compute_uv=False)
    if s[0] == 0.0:
        raise RankDeficientError("the input is zero in every record: nothing excites the system")
    tol = max(input_part.shape) * np.finfo(float).eps * s[0] * 1e3
    rank = int(np.sum(s > tol))
    if rank < input_part.shape[1]:
        raise RankDeficientError(
            f"the input does not excite the system: its {p + 1} lagged copies span rank {rank} of "
            f"{input_part.shape[1]} (condition {s[0] / max(s[-1], np.finfo(float).tiny):.3g}); "
            "use a richer input (the identification pilot) or a smaller p"
        )


def system_markov_parameters(obs: ObserverMarkovParameters, count: int) -> FloatArray:
    """Y_0 = D and Y_k = C A^(k-1) B for k = 1..count-1; shape (count, q, m).

    Y_k = h1_k + sum_{i=1..min(k,p)} h2_i Y_(k-i), with h1_k = 0 for k > p.
    """
    p = obs.p
    q, m = obs.d.shape
    out = np.zeros((count, q, m))
    out[0] = obs.d
    for k in range(1, count):
        acc = obs.h_input[k - 1].copy() if k <= p else np.zeros((q, m))
        for i in range(1, min(k, p) + 1):
            acc += obs.h_output[i - 1] @ out[k - i]
        out[k] = acc
    return out


def observer_gain_markov_parameters(obs: ObserverMarkovParameters, count: int) -> FloatArray:
    """Y_0^o = 0 and Y_k^o = C A^(k-1) G for k = 1..count-1; shape (count, q, q).

    Y_k^o = -h2_k + sum_{i=1..min(k-1,p)} h2_i Y_(k-i)^o, with h2_k = 0 for k > p.
    """
    p = obs.p
    q = obs.d.shape[0]
    out = np.zeros((count, q, q))
    for k in range(1, count):
        acc = -obs.h_output[k - 1].copy() if k <= p else np.zeros((q, q))
        for i in range(1, min(k - 1, p) + 1):
            acc += obs.h_output[i - 1] @ out[k - i]
        out[k] = acc
    return out
