"""design: model file in, controller file out (LQR by Bryson's rule on the outputs, eq. 29), with margins.

    atlantis-design MODEL.yaml -o CONTROLLER.yaml [--cross-track-max-m Y] [--rudder-angle-max-deg 10] [--design-speed-mps 2]
                    [--form current|predictor] [--disturbances rudder_trim|both|cross_track_drift|none]
                    [--observer okid|kalman] [--gps-error-state | --no-gps-error-state] [--config DESIGN.yaml]
                    [--latency-s 0.02] [--return-from-m 2 5 10] [--rudder-stop-deg 25] [--no-governor] [--force]
                    [--family-dir DIR]

Robust criteria: every design is also evaluated on the identified
model and on perturbed ones (rudder gain, yaw lag, latency, speed:
:mod:`atlantis_gnc.core.design.robustness`), its balanced disk margin and
peak sensitivity Ms (python-control's disk_margins) printed per case against
the criteria of the design configuration (``params/design/design.yaml``,
:mod:`atlantis_gnc.core.design.config`: disk margin >= 0.5, Ms <= 2). The
observer is the configuration's (``observer``, shipped kalman; ``--observer``
chooses): OKID's G (``okid``, the paper's, eq. 31), or a Kalman gain designed
from the sensors' noise and an input process noise (:mod:`atlantis_gnc.core.design.observer`, current form; ``--gps-error-state``, default the
configuration's kalman.gps_error_state, adds the GPS's slow error as a Gauss-Markov state); then y_max is
the tightest of the configuration's grid that meets the criteria (and the
checks below), and a design that misses them is refused unless --force. With
the Kalman observer the same K with OKID's G is printed beside it.

For every design it prints K, the closed-loop poles and the loop's gain, phase
and delay margins (loop broken at the rudder-rate input, on the identified
model with the modelled command latency: :mod:`atlantis_gnc.core.design.margins`),
and for the design it writes, whether it comes back to the line from 2, 5 and
10 m against the rudder's rate limit and stops (:mod:`atlantis_gnc.core.design.large_signal`:
a limit cycle the linear margins do not show), flown as the controller flies it, through the
reference governor (:mod:`atlantis_gnc.core.control.governor`; --no-governor: the LQR alone). It refuses (exit 2) a design
whose delay margin is below one GNC period, whose gains steer away from the
line, or that does not come back, unless --force. Without --cross-track-max-m
the y_max is the smallest of MARGIN_GRID_M (from --min-cross-track-max-m, default
0.3 m) that keeps that delay margin and comes back.

By default the LQG carries the rudder-trim disturbance state
(:mod:`atlantis_gnc.core.control.disturbance`; --disturbances both adds the
cross-track drift) and uses the current estimator form; --form predictor
--disturbances none gives the paper's controller.

With --family-dir it also designs the family over y_max, writes family.txt
(K, closed-loop poles and margins per y_max), the pole-zero plot of Fig. 10
(closed-loop poles, zeros of the plant from the rudder-rate command to the
cross-track) and margins.png (gain, phase and delay margins over y_max).

The cost is on cross-track and, beyond the paper, on the rudder angle
(delta_max 10 deg: it buys delay margin; --rudder-angle-max-deg inf for the
paper's cross-track-only cost), none on the azimuth (psi_max = inf). For a
speed-normalized model the cross-track maximum is converted at the design
speed (EXACT: y_max / V^2); with EXACT normalization the resulting controller
is the same at every speed, which is the point of eq. (26)-(28).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import control
import numpy as np
import scipy.signal

from atlantis_gnc.core.common import ACTUATOR_RUDDER_RATE_LIMIT_RAD_S, AtlantisGncError, DesignError, one_line
from atlantis_gnc.core.control import (
    ControllerDesign,
    ControllerKind,
    Disturbance,
    DisturbanceSpec,
    EstimatorForm,
    LqgController,
    design_controller,
    save_controller,
)
from atlantis_gnc.core.control.governor import DEFAULT_GOVERNOR, GovernorSettings
from atlantis_gnc.core.design import (
    DEFAULT_LATENCY_S,
    DEFAULT_RUDDER_STOP_RAD,
    DEFAULT_STARTS_M,
    OBSERVERS,
    DesignConfig,
    DesignMargins,
    LargeSignalReturn,
    MarginError,
    Robustness,
    load_design_config,
    loop_margins,
    perturbed_plants,
    require_delay_margin,
    returns_from,
    robustness,
    with_kalman_observer,
)
from atlantis_gnc.core.identification import physical_signs
from atlantis_gnc.core.model import Normalization, StateSpaceModel, load_model

__all__ = ["main", "normalized_cross_track_max", "FAMILY_CROSS_TRACK_MAX_M", "MARGIN_GRID_M", "design_family",
           "plant_zeros", "margin_family", "default_cross_track_max", "steers_toward_line", "SteeringError", "LargeSignalError",
           "DEFAULT_FORM", "DEFAULT_RUDDER_ANGLE_MAX_DEG", "default_disturbances", "RobustnessError",
           "robust_cross_track_max", "default_config_path", "with_observer"]

FAMILY_CROSS_TRACK_MAX_M = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
"""The y_max of the design family, m (Fig. 10)."""
DEFAULT_TARGET_DELAY_MARGIN_PERIODS = 1.0
"""The delay margin the default y_max keeps, in GNC periods (the refusal limit)."""
DEFAULT_MIN_CROSS_TRACK_MAX_M = 0.3
"""The smallest y_max the default considers, m: kept, for tracking rather than for large signals. With the LQR
alone every design below it limit-cycled on the demo's model from a 5-8 m start. The controller now flies intercepts
through the reference governor (core.control.governor) and the large-signal check flies it so: on the demo's model
every y_max of the grid then comes back, and without the floor (--min-cross-track-max-m 0) the tool picks 0.05 m,
which through the governor also comes back from 5 m against the simulated boat (test_ctrl_offset_free's no-windup
run; the clip lost the line there, STE std 8 m). But that design does not track: offsets of 0.46-0.50 m remain after
a 3 deg trim step and 0.08 m in a 0.1 m/s current (targets 0.02 m; the same with the clip), and the rate limit is hit
on 27 % of the steady steps at 2 m/s, 64 % at 1.5 m/s (bench/bench_large_signal.py, nominal plant; 0.3 m: 0 % and
0.7 %). The noise, not the intercept, now sets the smallest y_max; a criterion for it (the steady rate use on the
sensors' noise over the speed range) is what would replace this floor."""
MARGIN_GRID_M = (0.05, 0.075, 0.1, 0.125, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0)
"""The y_max searched for the default: the smallest keeping a delay margin of one GNC period, m."""
DEFAULT_RUDDER_ANGLE_MAX_DEG = math.inf
"""Bryson delta_max of the tool's default design, deg: the paper's cost on the cross-track alone. A cost on the
rudder angle (e.g. 10 deg) buys delay margin on bench/bench_control.py's model (the smallest y_max keeping one
period goes from 0.15 to 0.1 m) but not tracking on the demo's: offline from 5 m at y_max 0.3 m, current form,
STE std 0.160 m with 10 deg against 0.145 m without."""
DEFAULT_DISTURBANCES = "rudder_trim"
"""The tool's default disturbance states: the rudder trim (`--disturbances none` for the paper's controller).
The estimator propagates with the rate that moved the rudder (up to its stops), and the trim estimate changes
at most 0.5 deg/s (core/control/disturbance.py)."""
DEFAULT_FORM = EstimatorForm.CURRENT
"""The estimator form of the tool's default design (chosen by the offline lockstep bench: bench/bench_control.py)."""


def default_disturbances(design_speed_mps: float, *, rudder_trim: bool = True, cross_track_drift: bool = False) -> DisturbanceSpec | None:
    """The tool's disturbance states, sized at `design_speed_mps`; None for neither.

    The rudder trim by default; the cross-track drift only when asked: the
    azimuth error comes from the GPS course, so a current or leeway already
    shows in it and the drift state has nothing left to explain but the slow
    GPS error, which it then follows (bench/bench_control.py: with it, the
    STE std grows by 0.01-0.02 m, or, with a slow walk, the offset takes
    minutes to settle).
    """
    kinds = tuple(k for k, on in ((Disturbance.RUDDER_TRIM, rudder_trim), (Disturbance.CROSS_TRACK_DRIFT, cross_track_drift)) if on)
    return DisturbanceSpec(disturbances=kinds, design_speed_mps=design_speed_mps) if kinds else None


class SteeringError(DesignError):
    """A controller that steers the kinematic boat (eq. 22) away from the line: its model's signs are not physical."""


class LargeSignalError(DesignError):
    """A controller that does not come back to the line from metres off it against the rudder's rate limit and stops
    (a limit cycle the linear margins do not show: :mod:`atlantis_gnc.core.design.large_signal`)."""


class RobustnessError(DesignError):
    """A design that misses the robust criteria of the design configuration (disk margin, Ms on perturbed models)."""


def default_config_path() -> Path:
    """The installed design configuration, share/atlantis_gnc/params/design/design.yaml (else the source tree's)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory("atlantis_gnc")) / "params" / "design" / "design.yaml"
    except PackageNotFoundError:
        return Path(__file__).resolve().parents[2] / "params" / "design" / "design.yaml"


def with_observer(design: ControllerDesign, observer: str, config: DesignConfig) -> ControllerDesign:
    """`design` with the observer `observer` ("okid": as identified; "kalman": the configuration's Kalman gain,
    with the GPS-error state when the configuration's kalman.gps_error_state says so)."""
    if observer == "kalman":
        return with_kalman_observer(design, config.kalman.noise, gps_error_state=config.kalman.gps_error_state,
                                    gps_error_limit_m=config.kalman.gps_error_limit_m)
    return replace(design, provenance={**design.provenance, "observer": "okid"})


def robust_cross_track_max(model: StateSpaceModel, config: DesignConfig, *, observer: str, design_speed_mps: float,
                           rudder_rate_max_rad_s: float, rudder_angle_max_rad: float, form: EstimatorForm,
                           disturbances: DisturbanceSpec | None, latency_s: float = DEFAULT_LATENCY_S,
                           starts_m: Sequence[float] = DEFAULT_STARTS_M,
                           rudder_stop_rad: float = DEFAULT_RUDDER_STOP_RAD,
                           plants: Sequence[tuple[str, control.StateSpace]] | None = None,
                           governor: GovernorSettings | None = DEFAULT_GOVERNOR,
                           ) -> tuple[float, ControllerDesign, Robustness]:
    """The tightest y_max of the configuration's grid whose LQG (with `observer`) meets the robust criteria, keeps
    a delay margin of one GNC period, steers to the line and comes back from each of `starts_m` (through the
    reference governor of `governor`; None: the LQR alone).

    Raises
    ------
    RobustnessError
        When no y_max of the grid does (the message gives the most robust one's figures).
    """
    plants = perturbed_plants(model, config.perturbations) if plants is None else plants
    tried: list[str] = []
    for y_max in config.kalman.cross_track_max_grid_m:
        try:
            base = design_controller(model, cross_track_max=normalized_cross_track_max(y_max, design_speed_mps, model.normalization),
                                     rudder_rate_max_rad_s=rudder_rate_max_rad_s, rudder_angle_max=rudder_angle_max_rad,
                                     kind=ControllerKind.LQG, form=form, disturbances=disturbances)
            design = with_observer(base, observer, config)
            margins = loop_margins(design, latency_s=latency_s)
        except AtlantisGncError as exc:
            tried.append(f"{y_max:g} m: {exc}")
            continue
        figures = robustness(design, config.perturbations, plants=plants)
        failures = figures.failures(config.criteria)
        if failures:
            tried.append(f"{y_max:g} m: {figures.describe()} (misses {', '.join(failures)})")
            continue
        if not (margins.closed_loop_stable and margins.delay_margin_s >= model.dt_s):
            tried.append(f"{y_max:g} m: delay margin {margins.delay_margin_s:.3f} s")
            continue
        if not steers_toward_line(design, design_speed_mps=design_speed_mps):
            tried.append(f"{y_max:g} m: steers away from the line")
            continue
        stuck = [r for r in returns_from(design, starts_m, design_speed_mps=design_speed_mps,
                                         rudder_stop_rad=rudder_stop_rad, governor=governor) if not r.returned]
        if stuck:
            tried.append(f"{y_max:g} m: {stuck[0].describe()}")
            continue
        return y_max, design, figures
    raise RobustnessError(f"no y_max of {list(config.kalman.cross_track_max_grid_m)} m with the {observer} observer "
                          f"meets the robust criteria and the checks: " + "; ".join(tried))


def normalized_cross_track_max(cross_track_max_m: float, design_speed_mps: float, kind: Normalization) -> float:
    """y_max in the model's cross-track units at the design speed."""
    return cross_track_max_m / max(design_speed_mps, 1e-9) ** Normalization(kind).cross_track_power


def design_family(model: StateSpaceModel, *, kind: ControllerKind, design_speed_mps: float, rudder_rate_max_rad_s: float,
                  cross_track_max_m: tuple[float, ...] = FAMILY_CROSS_TRACK_MAX_M,
                  form: EstimatorForm = EstimatorForm.PREDICTOR,
                  disturbances: DisturbanceSpec | None = None,
                  rudder_angle_max_rad: float = math.inf) -> list[tuple[float, ControllerDesign]]:
    """(y_max m, design) for each y_max of the family."""
    return [
        (y_max, design_controller(
            model, cross_track_max=normalized_cross_track_max(y_max, design_speed_mps, model.normalization),
            rudder_rate_max_rad_s=rudder_rate_max_rad_s, kind=kind, rudder_angle_max=rudder_angle_max_rad,
            form=form if kind is ControllerKind.LQG else EstimatorForm.PREDICTOR,
            disturbances=disturbances if kind is ControllerKind.LQG else None))
        for y_max in cross_track_max_m
    ]


def margin_family(family: Sequence[tuple[float, ControllerDesign]], *, latency_s: float = DEFAULT_LATENCY_S
                  ) -> list[tuple[float, ControllerDesign, DesignMargins | None]]:
    """Each design of `family` with its margins (None where the design failed to give any)."""
    out: list[tuple[float, ControllerDesign, DesignMargins | None]] = []
    for y_max, d in family:
        try:
            out.append((y_max, d, loop_margins(d, latency_s=latency_s)))
        except (AtlantisGncError, ValueError, np.linalg.LinAlgError):
            out.append((y_max, d, None))
    return out


def default_cross_track_max(model: StateSpaceModel, *, kind: ControllerKind, design_speed_mps: float,
                            rudder_rate_max_rad_s: float, form: EstimatorForm, disturbances: DisturbanceSpec | None,
                            latency_s: float = DEFAULT_LATENCY_S, grid_m: Sequence[float] = MARGIN_GRID_M,
                            rudder_angle_max_rad: float = math.inf,
                            minimum_delay_margin_s: float | None = None,
                            starts_m: Sequence[float] = DEFAULT_STARTS_M,
                            rudder_stop_rad: float = DEFAULT_RUDDER_STOP_RAD,
                            governor: GovernorSettings | None = DEFAULT_GOVERNOR,
                            ) -> tuple[float, ControllerDesign, DesignMargins]:
    """The smallest y_max of `grid_m` whose design keeps a delay margin of `minimum_delay_margin_s` (default one
    GNC period), steers to the line, and comes back to it from each of `starts_m` against the rate limit and the
    rudder stops (:mod:`atlantis_gnc.core.design.large_signal`, through the reference governor of `governor`,
    None: the LQR alone; no starts: not checked).

    Raises
    ------
    MarginError
        When no y_max of the grid does.
    """
    minimum = model.dt_s if minimum_delay_margin_s is None else minimum_delay_margin_s
    best: tuple[float, float] = (-math.inf, math.nan)
    failure = ""
    limit_cycles: list[str] = []
    for y_max in sorted(grid_m):
        try:
            design = design_family(model, kind=kind, design_speed_mps=design_speed_mps, rudder_rate_max_rad_s=rudder_rate_max_rad_s,
                                   cross_track_max_m=(y_max,), form=form, disturbances=disturbances,
                                   rudder_angle_max_rad=rudder_angle_max_rad)[0][1]
            margins = loop_margins(design, latency_s=latency_s)
        except AtlantisGncError as exc:
            failure = f"; the design failed at y_max {y_max:g} m: {exc}"
            continue
        if margins.closed_loop_stable and margins.delay_margin_s >= minimum and steers_toward_line(
                design, design_speed_mps=design_speed_mps):
            stuck = [r for r in returns_from(design, starts_m, design_speed_mps=design_speed_mps,
                                             rudder_stop_rad=rudder_stop_rad, governor=governor) if not r.returned]
            if not stuck:
                return y_max, design, margins
            limit_cycles.append(f"{y_max:g} m ({stuck[0].describe()})")
            continue
        best = max(best, (margins.delay_margin_s, y_max))
    if limit_cycles:
        raise LargeSignalError(
            f"no y_max in {list(grid_m)} m both keeps a delay margin of {minimum:g} s and comes back to the line against "
            f"the rudder's rate limit and stops; those with the margin do not: {'; '.join(limit_cycles)}. The model "
            f"(order {model.n_states}) may be one the data do not justify: identify again (longer passes, or --order), "
            "or pass --cross-track-max-m with --force")
    raise MarginError(f"no y_max in {list(grid_m)} m keeps a delay margin of {minimum:g} s with latency {latency_s:g} s; "
                      + (f"the best was {best[0]:.3f} s at y_max {best[1]:g} m" if math.isfinite(best[0]) else "no design")
                      + failure)


def steers_toward_line(design: ControllerDesign, *, design_speed_mps: float = 2.0, seconds: float = 90.0) -> bool:
    """Whether the controller brings the paper's kinematic boat (eq. 22 / 28) back from a cross-track offset.

    The identified model's coordinates and signs come from data; the
    kinematic model's are physics (delta > 0 turns to port, dY/dt = V psi).
    The controller, with its own estimator on its own model, closes the loop
    on the kinematic model (normalized as the design's model is, sampled at
    its period) from Y = 0.2 m at `design_speed_mps`: it must never exceed
    five times that, and end (the last 20 s) within half of it. A sign error
    diverges; a lag the kinematic model lacks only slows the return. A model with a flipped sign gives a controller that is
    fine on its model and steers away on the boat: no pole or margin
    reveals it, this does. The controller starts as core.control.control_loop starts a line (reset: the
    disturbance estimates frozen for settle_after_transient_s; a GPS-error state would otherwise take the
    offset for the fix's slow error).
    """
    from atlantis_gnc.core.control import discretize, kinematic_model, normalized_kinematic_model

    norm = design.model.normalization
    v = design_speed_mps
    if norm is Normalization.NONE:
        boat = kinematic_model(speed_mps=v)
    else:
        boat = normalized_kinematic_model(normalization=norm, speed_mps=v)
    boat = discretize(boat, design.model.dt_s)
    x = np.array([0.2 / v**norm.cross_track_power, 0.0, 0.0])
    start = abs(x[0])
    controller = LqgController(design)
    controller.reset()  # as the loop starts a line: the disturbance estimates wait for the base ones to converge
    steps = max(1, round(seconds / design.model.dt_s))
    tail = []
    for k in range(steps):
        u = controller.step(boat.c @ x).rudder_rate_rad_s
        x = boat.a @ x + boat.b[:, 0] * u
        if not np.all(np.isfinite(x)) or abs(x[0]) > 5 * start:
            return False
        if k >= steps - round(20.0 / design.model.dt_s):
            tail.append(abs(x[0]))
    return bool(np.mean(tail) < 0.5 * start)


def plant_zeros(model: StateSpaceModel) -> np.ndarray:
    """Transmission zeros from the input to the first output (cross-track)."""
    num, _ = scipy.signal.ss2tf(model.a, model.b, model.c[:1], model.d[:1])
    coefficients = np.trim_zeros(np.real_if_close(num[0]), "f")
    return np.roots(coefficients) if coefficients.size > 1 else np.zeros(0)


def describe(design: ControllerDesign, margins: DesignMargins | None) -> str:
    k = np.round(design.k, 4).tolist()
    kd = "" if design.augmentation is None else f", K_d {np.round(design.augmentation.k_d, 4).tolist()}"
    poles = np.round(np.sort(np.abs(design.closed_loop_poles)), 4).tolist()
    return f"K {k}{kd}; |poles| {poles}; {'no margins' if margins is None else margins.describe()}"


def write_family(out_dir: Path, model: StateSpaceModel, family: list[tuple[float, ControllerDesign]],
                 *, latency_s: float = DEFAULT_LATENCY_S, chosen_m: float | None = None) -> list[tuple[float, ControllerDesign, DesignMargins | None]]:
    from atlantis_gnc import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = margin_family(family, latency_s=latency_s)
    lines = ["y_max_m  K  |closed-loop poles|  margins"]
    for y_max, d, margins in rows:
        lines.append(f"{y_max:6.3f}  {np.round(d.k, 4).tolist()}  {np.round(np.sort(np.abs(d.closed_loop_poles)), 4).tolist()}  "
                     f"{'-' if margins is None else margins.describe()}")
    (out_dir / "family.txt").write_text("\n".join(lines) + "\n")
    plots.pole_zero({f"y_max {y:g} m": d.closed_loop_poles for y, d in family}, plant_zeros(model),
                    out_dir / "pole_zero.png", "closed-loop poles over y_max (Fig. 10)")
    nan = math.nan
    plots.margins_over_y_max(
        np.array([y for y, _, _ in rows]),
        gain_margin_db=np.array([nan if m is None else m.gain_margin_db for _, _, m in rows]),
        phase_margin_deg=np.array([nan if m is None else m.phase_margin_deg for _, _, m in rows]),
        delay_margin_s=np.array([nan if m is None else m.delay_margin_s for _, _, m in rows]),
        minimum_delay_margin_s=model.dt_s, chosen_m=chosen_m, path=out_dir / "margins.png",
        title=f"margins over y_max (latency {latency_s:g} s)")
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="atlantis-design", description=__doc__.splitlines()[0])
    parser.add_argument("model", help="model file (from atlantis-identify, or any atlantis_gnc/model file)")
    parser.add_argument("-o", "--output", required=True, help="controller file to write")
    parser.add_argument("--kind", choices=["lqg", "kinematic_lqr"], default="lqg")
    parser.add_argument("--cross-track-max-m", type=float, default=None,
                        help="Bryson y_max, m (default: the smallest of the margin grid that keeps a delay margin of one GNC period)")
    parser.add_argument("--azimuth-max-deg", type=float, default=math.inf, help="Bryson psi_max, deg (default inf)")
    parser.add_argument("--design-speed-mps", type=float, default=2.0, help="speed at which y_max is converted, m/s")
    parser.add_argument("--rudder-angle-max-deg", type=float, default=None,
                        help="Bryson delta_max, deg (default: inf with the okid observer, the paper's cost on the "
                             "cross-track alone; the configuration's kalman.rudder_angle_max_rad with the kalman one)")
    parser.add_argument("--observer", choices=list(OBSERVERS), default=None,
                        help="the LQG's observer: okid (the identified G, the paper's) or kalman (designed from the "
                             "configuration's noise, current form); default: the configuration's observer")
    parser.add_argument("--gps-error-state", action=argparse.BooleanOptionalAction, default=None,
                        help="with the kalman observer, estimate the GPS's slow error as a Gauss-Markov state "
                             "(core.control.disturbance's gps_error: the boat's position is regulated, not the fix); "
                             "default: the configuration's kalman.gps_error_state")
    parser.add_argument("--config", type=Path, default=None,
                        help="design configuration (robust criteria, perturbations, observer noise; default: the "
                             "installed params/design/design.yaml)")
    parser.add_argument("--rudder-rate-max-deg-s", type=float, default=25.0, help="Bryson u_max and the command limit, deg/s")
    parser.add_argument("--form", choices=[f.value for f in EstimatorForm], default=DEFAULT_FORM.value,
                        help=f"estimator form of the LQG (default {DEFAULT_FORM.value})")
    parser.add_argument("--disturbances", choices=["rudder_trim", "both", "cross_track_drift", "none"],
                        default=DEFAULT_DISTURBANCES,
                        help="disturbance states of the LQG (default rudder_trim: estimates a rudder trim; both "
                             "adds the cross-track drift; none: the paper's controller)")
    parser.add_argument("--latency-s", type=float, default=DEFAULT_LATENCY_S, help="modelled command latency for the margins, s")
    parser.add_argument("--target-delay-margin-periods", type=float, default=DEFAULT_TARGET_DELAY_MARGIN_PERIODS,
                        help="without --cross-track-max-m, the y_max chosen is the smallest whose delay margin is at "
                             "least this many GNC periods (default 1)")
    parser.add_argument("--min-cross-track-max-m", type=float, default=DEFAULT_MIN_CROSS_TRACK_MAX_M,
                        help="without --cross-track-max-m, the smallest y_max considered, m (default 0.3: tighter "
                             "designs come back through the governor but saturate the rate on the sensors' noise while "
                             "tracking)")
    parser.add_argument("--no-governor", action="store_true",
                        help="the large-signal check flies the LQR alone (a controller run with governor_enabled "
                             "false), not through the reference governor")
    parser.add_argument("--rudder-stop-deg", type=float, default=math.degrees(DEFAULT_RUDDER_STOP_RAD),
                        help="the rudder's stops for the large-signal check, deg (default 25, the Atlantis')")
    parser.add_argument("--return-from-m", type=float, nargs="*", default=list(DEFAULT_STARTS_M),
                        help="offsets the controller must come back from against the rate limit and the stops, m "
                             "(default 2 5 10; none: not checked)")
    parser.add_argument("--force", action="store_true",
                        help="write the controller even when its margins, steering or large-signal return fail the checks")
    parser.add_argument("--family-dir", type=Path, help="also write the y_max family (family.txt, pole_zero.png, margins.png) here")
    args = parser.parse_args(argv)
    limit_deg_s = math.degrees(ACTUATOR_RUDDER_RATE_LIMIT_RAD_S)
    if not (math.isfinite(args.rudder_rate_max_deg_s) and 0.0 < args.rudder_rate_max_deg_s <= limit_deg_s):
        print(f"atlantis-design: error: --rudder-rate-max-deg-s must be in (0, {limit_deg_s:.4f}] deg/s, the actuator's "
              f"limit ({ACTUATOR_RUDDER_RATE_LIMIT_RAD_S} rad/s, the CAN database's RudderCommand range); "
              f"found {args.rudder_rate_max_deg_s:g}", file=sys.stderr)
        return 2
    try:
        config = load_design_config(args.config or default_config_path())
        observer = args.observer or config.observer
        if args.gps_error_state is not None:
            config = replace(config, kalman=replace(config.kalman, gps_error_state=args.gps_error_state))
        if args.gps_error_state and observer != "kalman":
            raise DesignError("--gps-error-state is a state of the kalman observer's design (--observer kalman); "
                              "with OKID's G, core.control.disturbance.augment can carry it (observable, stable), "
                              "but the tool does not offer that design")
        model = load_model(args.model, require_observer=args.kind == "lqg")
        signs = physical_signs(model) if model.n_outputs == 3 and model.n_inputs == 1 else None
        if signs is not None and signs.problems and not args.force:
            raise SteeringError("the model's signs are not the boat's (" + "; ".join(signs.problems) + "): a controller designed "
                                "on it steers away from the line; check the identification, or --force")
        kind = ControllerKind[args.kind.upper()]
        lqg = kind is ControllerKind.LQG
        form = EstimatorForm(args.form) if lqg else EstimatorForm.PREDICTOR
        disturbances = default_disturbances(args.design_speed_mps, rudder_trim=args.disturbances in ("rudder_trim", "both"),
                                            cross_track_drift=args.disturbances in ("cross_track_drift", "both")) if lqg else None
        rate = math.radians(args.rudder_rate_max_deg_s)
        stop_rad = math.radians(args.rudder_stop_deg)
        if not (math.isfinite(stop_rad) and stop_rad > 0) or any(not (math.isfinite(v) and v > 0) for v in args.return_from_m):
            raise DesignError(f"--rudder-stop-deg and --return-from-m must be positive and finite; found "
                              f"{args.rudder_stop_deg:g} deg and {args.return_from_m} m")
        kalman = lqg and observer == "kalman"
        governor = None if args.no_governor else GovernorSettings()
        if kalman and form is not EstimatorForm.CURRENT:
            raise DesignError("the kalman observer is designed for the current form: --form current")
        if args.rudder_angle_max_deg is not None:
            delta_max = math.radians(args.rudder_angle_max_deg)
        else:
            delta_max = config.kalman.rudder_angle_max_rad if kalman else math.radians(DEFAULT_RUDDER_ANGLE_MAX_DEG)
        for line in config.describe():
            print(f"design configuration: {line}")
        psi_max = math.radians(args.azimuth_max_deg) / (
            max(args.design_speed_mps, 1e-9) ** model.normalization.azimuth_power
        )
        y_max_m = args.cross_track_max_m
        plants = perturbed_plants(model, config.perturbations) if lqg else None  # the cases, built once
        if y_max_m is None and kalman and math.isinf(args.azimuth_max_deg):
            y_max_m, _, _ = robust_cross_track_max(model, config, observer=observer, design_speed_mps=args.design_speed_mps,
                                                   rudder_rate_max_rad_s=rate, rudder_angle_max_rad=delta_max, form=form,
                                                   disturbances=disturbances, latency_s=args.latency_s,
                                                   starts_m=args.return_from_m, rudder_stop_rad=stop_rad, plants=plants,
                                                   governor=governor)
            print(f"y_max {y_max_m:g} m: the tightest of {list(config.kalman.cross_track_max_grid_m)} m whose design with "
                  f"the kalman observer meets the robust criteria, keeps a delay margin of one GNC period"
                  + (f" and comes back from {', '.join(f'{v:g}' for v in args.return_from_m)} m" if args.return_from_m else ""))
        elif y_max_m is None and math.isinf(args.azimuth_max_deg):
            y_max_m, _, _ = default_cross_track_max(model, kind=kind, design_speed_mps=args.design_speed_mps,
                                                    rudder_rate_max_rad_s=rate, form=form, disturbances=disturbances,
                                                    latency_s=args.latency_s, rudder_angle_max_rad=delta_max,
                                                    minimum_delay_margin_s=args.target_delay_margin_periods * model.dt_s,
                                                    grid_m=[y for y in MARGIN_GRID_M if y >= args.min_cross_track_max_m],
                                                    starts_m=args.return_from_m if lqg else (),
                                                    rudder_stop_rad=stop_rad, governor=governor)
            print(f"y_max {y_max_m:g} m: the smallest of {[y for y in MARGIN_GRID_M if y >= args.min_cross_track_max_m]} m "
                  f"keeping a delay margin of "
                  f"{args.target_delay_margin_periods * model.dt_s:g} s ({args.target_delay_margin_periods:g} GNC periods)"
                  + (f" and coming back from {', '.join(f'{v:g}' for v in args.return_from_m)} m" if lqg and args.return_from_m else ""))
        elif y_max_m is None:
            y_max_m = 0.3
        design = design_controller(
            model, cross_track_max=normalized_cross_track_max(y_max_m, args.design_speed_mps, model.normalization),
            azimuth_max=psi_max, rudder_angle_max=delta_max, rudder_rate_max_rad_s=rate, kind=kind, form=form,
            disturbances=disturbances,
            provenance={"model_file": str(args.model), "cross_track_max_m": y_max_m,
                        "design_speed_mps": args.design_speed_mps, "latency_s": args.latency_s},
        )
        paper = design
        if lqg:
            design = with_observer(design, observer, config)
        margins = loop_margins(design, latency_s=args.latency_s)
        print(f"{kind.name} ({design.form.value} form, {observer if lqg else 'no'} observer, disturbances "
              f"{list(design.augmentation.names) if design.augmentation else 'none'}), y_max {y_max_m:g} m: "
              f"{describe(design, margins)}")
        if args.family_dir is not None:
            family = design_family(model, kind=kind, design_speed_mps=args.design_speed_mps, rudder_rate_max_rad_s=rate,
                                   cross_track_max_m=tuple(sorted(set(FAMILY_CROSS_TRACK_MAX_M) | set(MARGIN_GRID_M))),
                                   form=form, disturbances=disturbances, rudder_angle_max_rad=delta_max)
            for y, d, m in write_family(args.family_dir, model, family, latency_s=args.latency_s, chosen_m=y_max_m):
                print(f"  y_max {y:6.3f} m: {describe(d, m)}")
        figures: Robustness | None = None
        if lqg:
            figures = robustness(design, config.perturbations, plants=plants)
            print(f"robustness ({observer} observer), loop broken at the rudder-rate input:")
            for line in figures.table():
                print(f"  {line}")
            failures = figures.failures(config.criteria)
            verdict = "meets" if not failures else f"DOES NOT meet (misses {', '.join(failures)})"
            print(f"robust criteria (disk margin >= {config.criteria.min_disk_margin:g}, Ms <= "
                  f"{config.criteria.max_peak_sensitivity:g}): {verdict}; {figures.describe()}")
            if kalman:
                okid = robustness(paper, config.perturbations, plants=plants)
                print(f"  beside it, the paper's observer (OKID's G) with the same K: identified "
                      f"{okid.identified.describe()}; {okid.describe()}")
            if args.family_dir is not None:
                from atlantis_gnc import plots

                plots.robustness_cases(figures, criteria=config.criteria, path=args.family_dir / "robustness.png",
                                       title=f"disk margin and Ms per case ({observer} observer, y_max {y_max_m:g} m)")
            if failures and config.refuses(observer) and not args.force:
                raise RobustnessError(f"the design with the {observer} observer misses the robust criteria on "
                                      f"{', '.join(failures)} ({figures.describe()}); choose a larger "
                                      "--cross-track-max-m, identify again, or --force")
        require_delay_margin(margins, minimum_s=model.dt_s, force=args.force)
        if not steers_toward_line(design, design_speed_mps=args.design_speed_mps) and not args.force:
            raise SteeringError("the controller steers away from the line: closing the loop on the paper's kinematic "
                                "boat (eq. 22) it does not return from a 0.2 m offset (a sign of the model that is not "
                                "physical, or a design too tight for the lag-free kinematic boat); check the "
                                "identification, choose a larger y_max, or --force")
        returns: list[LargeSignalReturn] = []
        if lqg and args.return_from_m:
            returns = returns_from(design, args.return_from_m, design_speed_mps=args.design_speed_mps,
                                   rudder_stop_rad=stop_rad, governor=governor)
            print("large-signal return (rate limit, stops " f"{args.rudder_stop_deg:g} deg, "
                  f"{'the LQR alone' if governor is None else 'reference governor'}): "
                  + "; ".join(r.describe() for r in returns))
            stuck = [r for r in returns if not r.returned]
            if stuck and not args.force:
                raise LargeSignalError(
                    f"the controller does not come back to the line {stuck[0].describe()}: against the rudder's rate "
                    f"limit and stops it settles into a limit cycle the linear margins do not show; choose a larger "
                    f"--cross-track-max-m, identify again, or --force")
        design = replace(design, provenance={**design.provenance, "margins": {
            "gain_margin_db": margins.gain_margin_db, "phase_margin_deg": margins.phase_margin_deg,
            "delay_margin_s": margins.delay_margin_s, "latency_s": margins.latency_s},
            **({"robustness": {"observer": observer, "meets_criteria": figures.meets(config.criteria),
                               "worst_disk_margin": figures.worst_disk_margin,
                               "worst_peak_sensitivity": figures.worst_peak_sensitivity,
                               "identified_disk_margin": figures.identified.disk_margin,
                               "identified_peak_sensitivity": figures.identified.peak_sensitivity}}
               if figures is not None else {}),
            **({"large_signal_return": {"rudder_stop_deg": args.rudder_stop_deg, "design_speed_mps": args.design_speed_mps,
                                        "governor": governor is not None,
                                        "tail_max_m": {f"{r.start_m:g}": round(r.tail_max_m, 4) for r in returns}}}
               if returns else {})})
        save_controller(args.output, design)
    except (AtlantisGncError, OSError) as exc:
        print(f"atlantis-design: error: {one_line(exc)}", file=sys.stderr)
        return 2
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
