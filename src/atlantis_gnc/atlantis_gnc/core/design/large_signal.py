"""Does a controller come back to the line from metres off it, against the rudder's rate limit and its stops?

The margins (:mod:`atlantis_gnc.core.design.margins`) are those of the linear loop.
The rudder is not linear: its rate is limited (the controller clips its
command to the actuator's limit) and its angle stops at the stops. From a few
metres off the line a tight design asks for more rate than there is, the
rudder slews at its limit and the loop can settle into a limit cycle of
metres; the margins do not show it. Seen on the demo's identified model
(order 4): every design below y_max 0.3 m limit-cycled against the simulated
boat from a 5 m start; and an order-7 model identified from 180 m passes gave
designs, margins kept, that limit-cycled at y_max 0.3 and 0.6 m (STE std 5.6, 6.2 m)
and held at 1.0 m (0.20 m).

:func:`return_from` flies the design on its own model (in the model's
coordinates, from the state of least norm with the cross-track `start_m` at
the design speed and no azimuth error or rudder angle) with the command as the
controller sends it (clipped to its limit), and the stops as the actuator has
them: a rate moves the modelled rudder angle (the third output) only up to a
stop. It reports the largest |cross-track| over the
last `tail_s` of the run. On the two models above, with the Atlantis' stops
(25 deg) and starts of 2, 5 and 8 m, it refuses every design that
limit-cycled against the simulated boat and passes the order-4 model's
0.3 m one, which held from 2, 5 and 8 m. It errs on the safe side: on the
order-7 model it refuses every y_max up to 1.0 m (from 8 m), and the 1.0 m
design held against the simulated boat from 5 and 8 m (STE std 0.20 m).

Those figures are of the LQR alone. The controller now flies with the
reference governor of :mod:`atlantis_gnc.core.control.governor` (the
lqg_controller node's default), and so does the check by default
(`governor`; None: the LQR alone, as before): on the demo's model every
y_max of the design grid from 0.05 m then comes back from 2, 5 and 10 m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control import ControllerDesign, LqgController
from ..control.governor import DEFAULT_GOVERNOR, GovernorSettings, ReferenceGovernor

__all__ = ["LargeSignalReturn", "return_from", "returns_from", "DEFAULT_STARTS_M", "DEFAULT_RUDDER_STOP_RAD",
           "DEFAULT_TOLERANCE_M"]

DEFAULT_STARTS_M = (2.0, 5.0, 10.0)
"""Cross-track offsets (m) a design must come back from: the intercepts of issue 20 (the demo's starts are 2-5 m)."""
DEFAULT_RUDDER_STOP_RAD = math.radians(25.0)
"""The rudder's stops, rad (the Atlantis'; the simulated boat has the same)."""
DEFAULT_TOLERANCE_M = 0.5
"""Largest |cross-track| over the run's last `tail_s` that counts as back on the line, m (limit cycles are metres)."""


@dataclass(frozen=True)
class LargeSignalReturn:
    """One start: the offset (m), the largest |cross-track| (m) over the last `tail_s`, whether that is back."""

    start_m: float
    tail_max_m: float
    tolerance_m: float

    @property
    def returned(self) -> bool:
        return self.tail_max_m <= self.tolerance_m

    def describe(self) -> str:
        return f"from {self.start_m:g} m: {self.tail_max_m:.2f} m at the end ({'back' if self.returned else 'NOT back'})"


def return_from(design: ControllerDesign, start_m: float, *, design_speed_mps: float = 2.0,
                rudder_stop_rad: float = DEFAULT_RUDDER_STOP_RAD, seconds: float = 150.0, tail_s: float = 30.0,
                tolerance_m: float = DEFAULT_TOLERANCE_M, governor: GovernorSettings | None = DEFAULT_GOVERNOR
                ) -> LargeSignalReturn:
    """Fly `design` on its model from `start_m` (m) off the line at `design_speed_mps` (m/s) for `seconds` (s),
    with the reference governor of `governor` (None, or not enabled: the LQR alone)."""
    model = design.model
    if model.n_outputs != 3 or model.n_inputs != 1:
        raise ValueError(f"the large-signal check needs the model's (Y, psi, delta) outputs and one input; found "
                         f"{model.n_outputs} outputs, {model.n_inputs} inputs")
    v = max(design_speed_mps, 1e-9)
    power = model.normalization.cross_track_power
    x = np.linalg.pinv(model.c) @ np.array([start_m / v**power, 0.0, 0.0])
    controller = LqgController(design)
    controller.reset()  # as core.control.control_loop starts a line (the disturbance estimates settle first)
    shaper = ReferenceGovernor(design, governor) if governor is not None and governor.enabled else None
    limit = design.rudder_rate_limit_rad_s
    steps = max(1, round(seconds / model.dt_s))
    tail_steps = max(1, round(tail_s / model.dt_s))
    worst = 0.0
    for k in range(steps):
        y = model.c @ x
        y_model = y if shaper is None else shaper.shift(controller, y, v)
        u = float(np.clip(controller.step(y_model).rudder_rate_rad_s, -limit, limit))
        controller.command_sent(u)
        # the rudder stops at its stops: a rate moves it up to them (as the actuator and the estimator have it)
        moved = min(max(u, min(0.0, (-rudder_stop_rad - y[2]) / model.dt_s)), max(0.0, (rudder_stop_rad - y[2]) / model.dt_s))
        x = model.a @ x + model.b[:, 0] * moved
        cross_track_m = abs(float(y[0])) * v**power
        if not math.isfinite(cross_track_m):
            return LargeSignalReturn(start_m, math.inf, tolerance_m)
        if k >= steps - tail_steps:
            worst = max(worst, cross_track_m)
    return LargeSignalReturn(start_m, worst, tolerance_m)


def returns_from(design: ControllerDesign, starts_m: Sequence[float] = DEFAULT_STARTS_M,
                 **options: float | GovernorSettings | None) -> list[LargeSignalReturn]:
    """:func:`return_from` for each start."""
    return [return_from(design, start, **options) for start in starts_m]  # type: ignore[arg-type]
