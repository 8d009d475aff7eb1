"""ERA and ERA/DC realization (Juang and Pappa 1985; Juang, Cooper and Wright 1988).

Input: Markov parameters M_k = C A^(k-1) B, k = 1..K, of shape (q, r).
The block Hankel matrix H(k) has alpha block rows and beta block columns,
H(k)[i, j] = M_(k+i+j+1). With H(0) = U S V' truncated to order n:

    ERA:     A = S^-1/2 U' H(1) V S^-1/2,  B = first r columns of S^1/2 V',
             C = first q rows of U S^1/2.

ERA/DC works on the data correlations R(k) = H(k) H(0)' (alpha q square),
stacked in a block Hankel matrix of xi+1 blocks a side, which averages the
noise out before the SVD:

    Hc(0) = U S V',  A = S^-1/2 U' Hc(1) V S^-1/2,  P = (U S^1/2)[:alpha q],
    C = P[:q],  B = first r columns of pinv(P) H(0).

A realization is unique only up to a change of coordinates: compare
responses or poles, never matrices.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .errors import InsufficientDataError, OrderError
from .shapes import FloatArray

__all__ = ["RealizationMethod", "Realization", "block_hankel", "era", "suggest_order", "markov_count_needed"]


_ROUND_OFF_RATIO = 1e-10
"""Below this fraction of the first, a Hankel singular value is round-off."""


class RealizationMethod(enum.Enum):
    ERA = "era"
    ERA_DC = "era_dc"


@dataclass(frozen=True)
class Realization:
    """A (n, n), B (n, r), C (q, n), with the singular values that chose n.

    hankel_singular_values : singular values of H(0) (the order plot, Fig. 7).
    correlation_singular_values : of Hc(0), ERA/DC only (empty for ERA).
    """

    a: FloatArray
    b: FloatArray
    c: FloatArray
    hankel_singular_values: FloatArray
    correlation_singular_values: FloatArray
    method: RealizationMethod
    alpha: int
    beta: int
    xi: int


def markov_count_needed(alpha: int, beta: int, xi: int, method: RealizationMethod) -> int:
    """Number of Markov parameters M_1..M_K the realization reads (K)."""
    extra = 2 * xi + 1 if method is RealizationMethod.ERA_DC else 1
    return alpha + beta - 1 + extra


def block_hankel(markov: FloatArray, *, alpha: int, beta: int, shift: int) -> FloatArray:
    """H(shift) from `markov` (K, q, r) where markov[k - 1] = M_k; shape (alpha q, beta r)."""
    k_needed = alpha + beta - 1 + shift
    if markov.shape[0] < k_needed:
        raise InsufficientDataError(
            f"H({shift}) with alpha={alpha}, beta={beta} needs {k_needed} Markov parameters; found {markov.shape[0]}"
        )
    q, r = markov.shape[1:]
    h = np.empty((alpha * q, beta * r))
    for i in range(alpha):
        for j in range(beta):
            h[i * q:(i + 1) * q, j * r:(j + 1) * r] = markov[shift + i + j]
    return h


def era(
    markov: FloatArray,
    *,
    order: int | None,
    alpha: int,
    beta: int,
    method: RealizationMethod = RealizationMethod.ERA_DC,
    xi: int = 2,
) -> Realization:
    """Realize `markov` (K, q, r), markov[k-1] = M_k, at `order` (None: suggested).

    Raises
    ------
    OrderError
        `order` larger than the Hankel matrix allows, or < 1.
    InsufficientDataError
        Too few Markov parameters for alpha, beta and xi.
    """
    markov = np.asarray(markov, dtype=float)
    if markov.ndim != 3:
        raise ValueError(f"markov must have shape (K, q, r); found {markov.shape}")
    q, r = markov.shape[1:]
    h0 = block_hankel(markov, alpha=alpha, beta=beta, shift=0)
    h1 = block_hankel(markov, alpha=alpha, beta=beta, shift=1)
    if method is RealizationMethod.ERA:
        u, hsv, vt = np.linalg.svd(h0, full_matrices=False)
        n = _order(order, hsv, limit=min(h0.shape))
        a, left, right = _balanced(u, hsv, vt, h1, n)
        return Realization(a, right[:, :r], left[:q], hsv, np.zeros(0), method, alpha, beta, 0)

    if xi < 0:
        raise ValueError(f"xi must be >= 0; found {xi}")
    needed = markov_count_needed(alpha, beta, xi, method)
    if markov.shape[0] < needed:
        raise InsufficientDataError(
            f"ERA/DC with alpha={alpha}, beta={beta}, xi={xi} needs {needed} Markov parameters; found {markov.shape[0]}"
        )
    correlations = [block_hankel(markov, alpha=alpha, beta=beta, shift=k) @ h0.T for k in range(2 * xi + 2)]
    size = alpha * q
    hc0 = np.empty(((xi + 1) * size, (xi + 1) * size))
    hc1 = np.empty_like(hc0)
    for i in range(xi + 1):
        for j in range(xi + 1):
            hc0[i * size:(i + 1) * size, j * size:(j + 1) * size] = correlations[i + j]
            hc1[i * size:(i + 1) * size, j * size:(j + 1) * size] = correlations[i + j + 1]
    hsv = np.linalg.svd(h0, compute_uv=False)
    u, s, vt = np.linalg.svd(hc0, full_matrices=False)
    n = _order(order, hsv, limit=min(min(h0.shape), hc0.shape[0]))
    a, left, _ = _balanced(u, s, vt, hc1, n)
    observability = left[:size]
    c = observability[:q]
    b = (np.linalg.pinv(observability) @ h0)[:, :r]
    return Realization(a, b, c, hsv, s, method, alpha, beta, xi)


def _balanced(
    u: FloatArray, s: FloatArray, vt: FloatArray, shifted: FloatArray, n: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Truncate an SVD U S V' to n: A = S^-1/2 U' H(1) V S^-1/2, U S^1/2, S^1/2 V'."""
    un, vn = u[:, :n], vt[:n].T
    s_half = np.sqrt(s[:n])
    a = (un.T @ shifted @ vn) / np.outer(s_half, s_half)
    return a, un * s_half[None, :], s_half[:, None] * vn.T


def _order(order: int | None, hsv: FloatArray, *, limit: int) -> int:
    if order is None:
        return suggest_order(hsv, max_order=limit)
    if not isinstance(order, (int, np.integer)) or order < 1:
        raise OrderError(f"the model order must be an integer >= 1; found {order!r}")
    if order > limit:
        raise OrderError(f"order {order} is larger than the Hankel matrix allows ({limit}); raise alpha/beta or p")
    if hsv[order - 1] <= hsv[0] * _ROUND_OFF_RATIO:
        raise OrderError(
            f"order {order} asks for a state the data do not show: Hankel singular value {order} is "
            f"{hsv[order - 1]:.3g}, at round-off relative to the first ({hsv[0]:.3g})"
        )
    return int(order)


def suggest_order(hsv: FloatArray, *, max_order: int = 20, noise_factor: float = 8.0) -> int:
    """The number of Hankel singular values that stand above the noise floor.

    The floor is the median of the trailing half of the values (states the
    data do not hold); the order counts the values above `noise_factor` times
    it, between 1 and `max_order`. With noise-free data the floor is round-off
    and the count is exact.
    """
    s = np.sort(np.asarray(hsv, dtype=float))[::-1]
    if s.size == 0 or s[0] <= 0:
        raise OrderError("the Hankel matrix is zero: no order can be suggested")
    floor = max(float(np.median(s[s.size // 2:])), s[0] * np.finfo(float).eps * 10)
    count = int(np.sum(s > noise_factor * floor))
    return int(np.clip(count, 1, max_order))
