"""Large signals without detuning: a scalar reference governor around the line-tracking LQG.

A rate-limited chain of three integrators (rudder, heading, cross-track)
cannot be made globally stable by a saturated linear feedback (Sussmann,
Sontag and Yang, "A general result on the stabilization of linear systems
using bounded controls", IEEE TAC 1994): from metres off the line a tight
LQR asks for more rudder rate than there is, the rudder slews at its limit
and the loop can settle into a limit cycle. Clipping the measured
cross-track (today's 5 m) leaves the LQR the full clipped error, which a
tight design still cannot close at the rate limit; the design tool used to
avoid that by a floor on y_max (0.3 m), leaving most of the rate budget
unused while tracking.

The governor leaves the LQR as designed and changes only what it is asked to
close (Gilbert and Kolmanovsky; Garone, Di Cairano and Kolmanovsky,
"Reference and command governors for systems with constraints", Automatica
2017): the loop tracks a cross-track reference r (model units), and

    u(k) = sat(-K_a (x_hat(k) - v r(k)))                                    (G1)

with v the augmented state of a pure, persistent cross-track offset
(C v = [1, 0, 0], A v = v in the least-squares sense over three steps, as
the drift direction of :mod:`.disturbance`; disturbance rows 0). At a new
line r starts at the point of [0, Y] nearest 0 that is admissible for the
boat at the measured offset Y (0 for a start near the line: the LQG from its
reset, as without the governor; otherwise the estimate is set to the boat at
that offset), then moves toward 0 as fast as the predicted closed loop with r
held,

    x(j+1) = (A_a - B_a K_a) x(j) + B_a K_a v r,  j = 0 .. N-1              (G2)

keeps |u(j)| <= f u_lim, |delta(j)| <= delta_lim and |psi(j)| <= psi_lim
(j >= 1 for the angles: the present one r cannot change). Each constraint is
affine in r, so the admissible r is an interval [lo, hi] computed in closed
form (no solver, a few microseconds); r(k) is the point of
[0, r(k-1)] in it nearest 0 (monotone to 0), else r(k-1) held. Where the
angle limits cannot all be kept from the present state (a start at 60 deg),
the rate rows alone decide (counted: `relaxed_steps`). Once r = 0 the
command is the LQR's, exactly; a tracking loop whose plain LQR would exceed
the rate limit over the horizon (a gust, a jump of the fix) is captured
again: r jumps to the admissible point nearest 0 and returns from there
(counted: `captures`).

The estimator runs on the true measurement in the coordinates of the
reference: the caller gives the controller y - [r, 0, 0] and the estimate
is moved by -v (r(k) - r(k-1)) when r moves (:meth:`ReferenceGovernor.shift`),
so its innovation is that of the unshifted measurement (v is an
equilibrium: the shifted state obeys the same model) and the disturbance
estimates need not freeze while far off the line. The prediction (G2)
starts from the estimate before this step's update, x_hat(k|k-1) + v r(k-1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..common import FloatArray, as_vector
from .lqg import ControllerDesign, ControllerKind, LqgController

__all__ = ["GovernorSettings", "ReferenceGovernor", "offset_direction", "GOVERNOR_PARAMETERS", "DEFAULT_GOVERNOR"]

CROSS_TRACK, AZIMUTH, RUDDER = 0, 1, 2

GOVERNOR_PARAMETERS = ("governor_enabled", "governor_horizon_steps", "governor_rudder_rate_fraction",
                       "governor_rudder_angle_max_deg", "governor_azimuth_max_deg")
"""The lqg_controller node's parameters of :class:`GovernorSettings` (ROS units: degrees where the name says so)."""


@dataclass(frozen=True)
class GovernorSettings:
    """What the governor keeps the predicted loop within, and over how many GNC periods.

    `rudder_rate_fraction` of the design's rate limit for |u|; `rudder_angle_max_rad` for the
    rudder angle (below the 25 deg stops, so the stop freeze of the estimates stays out of an
    intercept); `azimuth_max_rad` for the azimuth error, the intercept angle. `enabled` False:
    the cross-track clip of today (:func:`.lqg.measurement`).
    """

    enabled: bool = True
    horizon_steps: int = 60
    rudder_rate_fraction: float = 1.0
    rudder_angle_max_rad: float = math.radians(15.0)
    azimuth_max_rad: float = math.radians(40.0)

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"governor enabled must be a bool; found {self.enabled!r}")
        if isinstance(self.horizon_steps, bool) or not isinstance(self.horizon_steps, int) or self.horizon_steps < 2:
            raise ValueError(f"governor horizon_steps must be an integer >= 2; found {self.horizon_steps!r}")
        if not (math.isfinite(self.rudder_rate_fraction) and 0.0 < self.rudder_rate_fraction <= 1.0):
            raise ValueError(f"governor rudder_rate_fraction must be in (0, 1]; found {self.rudder_rate_fraction!r}")
        for name in ("rudder_angle_max_rad", "azimuth_max_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value < math.pi / 2):
                raise ValueError(f"governor {name} must be in (0, pi/2); found {value!r}")

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> GovernorSettings:
        """The settings of the lqg_controller node's parameter values (:data:`GOVERNOR_PARAMETERS`).

        Raises
        ------
        ValueError
            A parameter missing (the message names it and those present) or a value refused.
        """
        missing = [n for n in GOVERNOR_PARAMETERS if n not in parameters]
        if missing:
            raise ValueError(f"the controller's parameters have no {', '.join(missing)}; it has {sorted(parameters)}")
        p = parameters
        return cls(enabled=p["governor_enabled"], horizon_steps=p["governor_horizon_steps"],
                   rudder_rate_fraction=float(p["governor_rudder_rate_fraction"]),
                   rudder_angle_max_rad=math.radians(p["governor_rudder_angle_max_deg"]),
                   azimuth_max_rad=math.radians(p["governor_azimuth_max_deg"]))


DEFAULT_GOVERNOR = GovernorSettings()
"""The lqg_controller node's default settings (params/lqg_controller.yaml; test_governor.py keeps them equal)."""


def offset_direction(design: ControllerDesign) -> FloatArray:
    """v (n_a,): the estimate of a pure, persistent cross-track offset of one model unit.

    [C; C A; C A^2] v = [e_Y; e_Y; e_Y] in the least-squares sense on the base model (exactly e_Y for the
    kinematic model, whose state is its output), the disturbance rows 0.
    """
    m = design.model
    e_y = np.zeros(m.n_outputs)
    e_y[CROSS_TRACK] = 1.0
    o = np.vstack([m.c, m.c @ m.a, m.c @ m.a @ m.a])
    v = np.zeros(design.n_estimates if design.kind is ControllerKind.LQG else m.n_states)
    v[:m.n_states] = np.linalg.lstsq(o, np.tile(e_y, 3), rcond=None)[0]
    return v


class ReferenceGovernor:
    """The scalar reference governor of a design (see the module notes); `reference` is r (model units).

    Per GNC step, before the controller's step: ``y_model = governor.shift(controller, y, speed_mps)``;
    at a reset of the estimator: :meth:`reset`. `captures`, `relaxed_steps` and `held_steps` count what
    it had to do.
    """

    def __init__(self, design: ControllerDesign, settings: GovernorSettings | None = None) -> None:
        self.design = design
        self.settings = settings or GovernorSettings()
        if design.kind is ControllerKind.LQG:
            a, b, c, _, k = design.matrices()
        else:
            a, b, c, k = design.model.a, design.model.b, design.model.c, design.k
        self.v = offset_direction(design)
        self.rate_limit_rad_s = self.settings.rudder_rate_fraction * design.rudder_rate_limit_rad_s
        self.g_x, self.g_r = _closed_loop_rows(a, b, k, c, self.v, self.settings.horizon_steps)
        self.reference: float | None = None
        self.captures = 0
        self.relaxed_steps = 0
        self.held_steps = 0
        self.active_steps = 0

    def reset(self) -> None:
        """Forget the reference: the next step starts it at the measured cross-track."""
        self.reference = None

    def _limits(self, speed_mps: float) -> FloatArray:
        """[u, delta, psi] limits per predicted step (3N,), in model units at `speed_mps`."""
        m = self.design.model
        v = max(float(speed_mps), m.speed_floor_mps) if math.isfinite(speed_mps) else m.speed_floor_mps
        psi = self.settings.azimuth_max_rad / v ** m.normalization.azimuth_power
        return np.tile([self.rate_limit_rad_s, self.settings.rudder_angle_max_rad, psi], self.settings.horizon_steps)

    def feasible_interval(self, x: FloatArray, speed_mps: float, *, rate_only: bool = False) -> tuple[float, float]:
        """The interval of r (model units) whose predicted loop (G2) from `x` (true coordinates) keeps the limits.

        Empty when lo > hi. The angle rows of step 0 (the present) are left out; `rate_only` keeps the rate
        rows alone.
        """
        x = as_vector("x", x, self.g_x.shape[1])
        a, b, lim = self.g_x @ x, self.g_r, self._limits(speed_mps)
        keep = np.ones(a.size, dtype=bool)
        keep[1:3] = False
        if rate_only:
            keep[1::3] = False
            keep[2::3] = False
        a, b, lim = a[keep], b[keep], lim[keep]
        tiny = 1e-12
        flat = np.abs(b) <= tiny
        if np.any(np.abs(a[flat]) > lim[flat]):
            return math.inf, -math.inf
        lo, hi = -math.inf, math.inf
        pos, neg = b > tiny, b < -tiny
        if pos.any():
            hi = min(hi, float(np.min((lim[pos] - a[pos]) / b[pos])))
            lo = max(lo, float(np.max((-lim[pos] - a[pos]) / b[pos])))
        if neg.any():
            hi = min(hi, float(np.min((-lim[neg] - a[neg]) / b[neg])))
            lo = max(lo, float(np.max((lim[neg] - a[neg]) / b[neg])))
        return lo, hi

    def next_reference(self, x: FloatArray, previous: float, speed_mps: float) -> float:
        """r(k) from the estimate `x` (true coordinates) and r(k-1) = `previous` (see the module notes)."""
        lo, hi = self.feasible_interval(x, speed_mps)
        if lo > hi:
            self.relaxed_steps += 1
            lo, hi = self.feasible_interval(x, speed_mps, rate_only=True)
        if previous == 0.0:
            if lo <= 0.0 <= hi or lo > hi:
                return 0.0
            self.captures += 1
            return lo if lo > 0.0 else hi
        seg_lo, seg_hi = min(0.0, previous), max(0.0, previous)
        low, high = max(lo, seg_lo), min(hi, seg_hi)
        if lo <= hi and low <= high:
            return min(max(0.0, low), high)
        self.held_steps += 1
        return previous

    def shift(self, controller: LqgController | None, y: FloatArray, speed_mps: float) -> FloatArray:
        """Decide r(k), move `controller`'s estimate into its coordinates, return y - [r, 0, 0] (model units).

        `controller` None (or the kinematic LQR, which has no estimator): the measurement is the state.
        """
        y = np.array(as_vector("y", y, self.design.model.n_outputs), dtype=float)
        estimating = controller is not None and self.design.kind is ControllerKind.LQG
        previous = self.reference
        if previous is None:  # a fresh estimate: r from the admissible part of [0, Y] for the boat at its offset Y
            offset = float(y[CROSS_TRACK])
            start = (controller.x_hat if estimating and controller is not None else 0.0) + self.v * offset
            r = self.next_reference(start, offset, speed_mps) if offset != 0.0 else 0.0
            if estimating and controller is not None and r != 0.0:
                controller.x_hat = controller.x_hat + self.v * (offset - r)
        else:
            x = controller.x_hat + self.v * previous if estimating and controller is not None else y.copy()
            r = self.next_reference(x, previous, speed_mps)
            if estimating and controller is not None and r != previous:
                controller.x_hat = controller.x_hat - self.v * (r - previous)
        self.reference = r
        self.active_steps += r != 0.0
        y[CROSS_TRACK] -= r
        return y


def _closed_loop_rows(a: FloatArray, b: FloatArray, k: FloatArray, c: FloatArray, v: FloatArray,
                      horizon: int) -> tuple[FloatArray, FloatArray]:
    """(G_x (3N, n), g_r (3N,)): [u_j; delta_j; psi_j] = G_x x0 + g_r r, j = 0..N-1, under (G1)-(G2)."""
    a_cl = a - b @ k
    kv = float((k @ v)[0])
    phi = np.eye(a.shape[0])
    gamma = np.zeros(a.shape[0])  # x_j's response to r (x_0 = 0)
    rows_x, rows_r = [], []
    for _ in range(horizon):
        rows_x.append(np.vstack([-k @ phi, c[RUDDER:RUDDER + 1] @ phi, c[AZIMUTH:AZIMUTH + 1] @ phi]))
        rows_r.append([kv - float((k @ gamma)[0]), float(c[RUDDER] @ gamma), float(c[AZIMUTH] @ gamma)])
        gamma = a_cl @ gamma + b[:, 0] * kv
        phi = a_cl @ phi
    return np.vstack(rows_x), np.asarray(rows_r, dtype=float).ravel()
