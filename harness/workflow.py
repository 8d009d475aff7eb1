"""The paper's workflow in simulation, step by step; the demo runs it whole, the end-to-end test shortened.

1. identification passes (the pilot of section 5.1 at several speeds), each
   run recorded to a rosbag2 bag by the recorder node;
2. `identify` (the installed executable) from those bags -> model file;
3. `design` -> controller file and the y_max family (Fig. 10);
4. closed-loop line following with the LQG controller under the trolling
   motor and under the wing sail in gusty wind, scored (STE, TSE) with the
   plots of Fig. 11-16;
5. the fixed-speed kinematic LQR against the velocity-invariant controllers
   across speeds (section 3), offline on the same plant model.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from atlantis_gnc import plots
from atlantis_gnc.core.control import (
    ControllerDesign,
    ControllerKind,
    IlosController,
    IlosParameters,
    LqgController,
    design_controller,
    discretize,
    ilos_parameters_from_settings,
    kinematic_model,
    measurement,
    normalized_kinematic_model,
)
from atlantis_gnc.core.model import Normalization, SpeedNormalization
from atlantis_gnc.core.navigation import GeoLine, LocalTangentPlane
from atlantis_gnc.core.navigation import TrackError as TrackErrorRecord
from atlantis_gnc.tools.design import normalized_cross_track_max
from atlantis_ros.graph import GraphError, executable_path
from atlantis_sim.core.offline import cross_track_std_m, run_offline
from atlantis_sim.core.plant import CatamaranPlant, PlantParameters
from harness.closed_loop import (
    UDP_MULTICAST_GROUP,
    ClosedLoopRun,
    Driver,
    SimRun,
    back_and_forth,
    straight_line,
)
from harness.run_monitor import RunSamples
from harness.sweep.simjobs import SimJob, run_jobs

__all__ = ["Workflow", "Scenario", "identification_runs", "identify_model", "design", "closed_loop", "closed_loops",
           "activity", "speed_comparison", "ilos_parameters", "demo_scenarios", "assess_targets", "envelope_table",
           "ENVELOPE_CONDITIONS", "RUN_TOPICS", "SCORE_KEYS"]

ORIGIN_DEG = (36.8, -121.8)
RUN_TOPICS = ["track_error", "rudder/command", "gps/fix", "gps/velocity", "controller/state"]
"""What the demo records of each run (the 100 Hz raw sensors are left to the recorder's defaults)."""
PASS_MARGIN_S = 60.0
"""Sim time allowed per pass beyond length / speed (the turn, the capture); the run ends with the mission."""
SCORE_KEYS = ("cross_track_mean_m", "cross_track_std_m", "true_cross_track_mean_m", "true_cross_track_std_m")
MIN_LOCKSTEP_SPEED = 2.0
"""Sim seconds per wall second a lockstep run reaches at the least here (for wall-clock timeouts only)."""
TOOL_TIMEOUT_S = 600.0
"""Bound on one offline tool run (identify, design: seconds each, minutes on a machine loaded many times over), s."""
RECORD_FROM_S = 1.0
"""Bags begin at this sim time: the start-up, when DDS may still be matching the recorder, is left out, so
every run of a scenario records the same samples."""


@dataclass(frozen=True)
class Workflow:
    """Where things go and how the simulation runs: in lockstep (the default, `speed_factor` None), or free
    against the wall clock at `speed_factor`."""

    out: Path
    params_dir: Path
    speed_factor: float | None = None
    domain_id: int | None = None
    can_interface: str = "udp_multicast"
    can_channel: str = UDP_MULTICAST_GROUP
    log: Any = field(default=print, repr=False)
    processes: int = 1
    """Runs side by side, each in a process and network namespace of its own (harness.sweep.run_jobs); 1: one after
    the other."""
    backend: str = "local"
    """Where those runs go (harness.sweep.run_many): local processes, or Ray tasks on a local instance ("ray")."""
    live: bool = False
    """Closed loops with the live view (standard_views, foxglove_bridge on ws://127.0.0.1:8765); one run at a time."""

    @property
    def can(self) -> dict[str, str]:
        return {"can_interface": self.can_interface, "can_channel": self.can_channel}

    def say(self, text: str) -> None:
        self.log(f"[demo] {text}")

    @property
    def pace(self) -> dict[str, object]:
        """plant_sim parameters for the pace of the run."""
        if self.speed_factor is None:
            return {"lockstep": True}
        return {"lockstep": False, "speed_factor": self.speed_factor}

    def wall_timeout_s(self, sim_s: float) -> float:
        """A generous bound on a run's wall time: a lockstep run on this 2-core machine goes at 5x or more."""
        return sim_s / (self.speed_factor or MIN_LOCKSTEP_SPEED) * 3 + 60

    def describe_pace(self) -> str:
        return "lockstep" if self.speed_factor is None else f"{self.speed_factor:g}x free-running"


def identification_runs(w: Workflow, speeds_mps: Sequence[float], *, length_m: float, passes: int = 2,
                        seed: int = 1) -> list[Path]:
    """One recorded run per speed: `passes` lines back and forth under the identification pilot (run side by
    side, `w.processes` at a time)."""
    lines = back_and_forth(ORIGIN_DEG, length_m=length_m, passes=passes)
    jobs, bags = [], []
    for i, speed in enumerate(speeds_mps):
        bag = w.out / "bags" / f"identification_{i + 1}_{speed:.1f}mps"
        if bag.exists():
            raise GraphError(f"{bag} exists already; choose another --out or remove it")
        duration = passes * (length_m / speed + PASS_MARGIN_S)
        w.say(f"identification run {i + 1}/{len(speeds_mps)}: {passes} passes of {length_m:.0f} m at {speed} m/s -> {bag.name}")
        jobs.append(SimJob(SimRun(
            lines=lines, duration_s=duration, driver=Driver.PILOT, record_bag=bag, settle_s=5.0,
            sim={**w.pace, "plant.cruise_speed_mps": speed, "plant.seed": seed + i},
            pilot={"seed": seed + i}, recorder={"topics": RUN_TOPICS, "record_from_s": RECORD_FROM_S},
            wall_timeout_s=w.wall_timeout_s(duration) * w.processes,
            **w.can,
        ), w.out / "logs" / bag.name))
        bags.append(bag)
    for bag, run in zip(bags, run_jobs(jobs, params_dir=w.params_dir, domain_id=w.domain_id or 0,
                                       processes=w.processes, backend=w.backend), strict=True):
        _require_clean_exit(run, bag.name)
        w.say(f"  {bag.name}: {run.sim_s:.0f} s sim in {run.wall_s:.0f} s wall ({run.steady_real_time_factor:.1f}x "
              f"once running, {w.describe_pace()})")
        _require_lockstep(run, bag.name, w)
    return bags


def _require_clean_exit(run: ClosedLoopRun, label: str) -> None:
    bad = {k: v for k, v in run.exit_codes.items() if v != 0}
    if bad:
        raise GraphError(f"{label}: nodes exited with {bad}")


def _require_lockstep(run: ClosedLoopRun, label: str, w: Workflow) -> None:
    """A lockstep run whose plant went on without a command is not the deterministic run it claims to be."""
    timeouts = run.samples.lockstep_timeouts()
    if w.speed_factor is None and timeouts:
        raise GraphError(f"{label}: the simulator went on without {timeouts} GNC command(s) (lockstep timeouts); "
                         f"node logs in {w.out / 'logs' / label}")


def _tool(executable: str, args: Sequence[str]) -> str:
    return _run(executable, [str(executable_path("atlantis_gnc", executable)), *args])


def _run(name: str, cmd: Sequence[str]) -> str:
    """`cmd`'s standard output; GraphError naming `name` when it fails or outlasts TOOL_TIMEOUT_S."""
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TOOL_TIMEOUT_S)
    except subprocess.TimeoutExpired as exc:
        raise GraphError(f"{name} did not finish within {TOOL_TIMEOUT_S:g} s (killed): {' '.join(cmd)}") from exc
    if proc.returncode != 0:
        raise GraphError(f"{name} failed (exit {proc.returncode}):\n{proc.stderr.strip()}")
    return proc.stdout


def identify_model(w: Workflow, bags: Sequence[Path], *, order: int | None, observer_order: int = 80) -> Path:
    """Run the `identify` executable on the bags; the model file."""
    model_file = w.out / "model.yaml"
    args = [*map(str, bags), "-o", str(model_file), "--report-dir", str(w.out / "identification"),
            "-p", str(observer_order)]
    if order is not None:
        args += ["--order", str(order)]
    w.say(f"identify: {len(bags)} bags, p = {observer_order}, order {order or 'from the Hankel singular values'}")
    for line in _tool("identify", args).splitlines():
        w.say(f"  {line}")
    return model_file


def design(w: Workflow, model_file: Path, *, cross_track_max_m: float | None = None,
           design_speed_mps: float = 2.0, options: Sequence[str] = ()) -> Path:
    """Run the `design` executable: LQG controller file, its margins and the y_max family.

    Without `cross_track_max_m` the tool picks the smallest y_max that keeps a
    delay margin of one GNC period (and refuses, exit 2, when none does);
    `options` go to the tool as they are (e.g. ``--disturbances rudder_trim``).
    """
    controller_file = w.out / "controller.yaml"
    args = [str(model_file), "-o", str(controller_file), "--kind", "lqg", "--design-speed-mps", str(design_speed_mps),
            "--family-dir", str(w.out / "design")]
    if cross_track_max_m is not None:
        args += ["--cross-track-max-m", str(cross_track_max_m)]
    for line in _tool("design", [*args, *options]).splitlines():
        w.say(f"  {line}")
    return controller_file


@dataclass(frozen=True)
class Scenario:
    """One closed-loop scenario: its summary key, the mission, the plant's parameters, how it is scored.

    `offset_from_s`: the mean offset is the mean STE over the scored samples
    stamped from then on (after a disturbance step has settled); None: over
    all scored samples.
    """

    name: str
    title: str
    lines: Sequence[GeoLine]
    duration_s: float
    sim: Mapping[str, object]
    settle_s: float = 40.0
    offset_from_s: float | None = None


def closed_loop(w: Workflow, name: str, controller_file: Path | None, lines: Sequence[GeoLine], *, duration_s: float,
                sim: Mapping[str, object], settle_s: float = 40.0, driver: Driver = Driver.CONTROLLER) -> dict[str, Any]:
    """One scored closed-loop run across processes, its plots and its summary entry."""
    scenario = Scenario(name, name, lines, duration_s, sim, settle_s)
    return closed_loops(w, [(scenario, driver, controller_file)])[0]


def closed_loops(w: Workflow, runs: Sequence[tuple[Scenario, Driver, Path | None]]) -> list[dict[str, Any]]:
    """Scored closed-loop runs, `w.processes` side by side; per run its plots and its summary entry, in order."""
    jobs, labels = [], []
    for scenario, driver, controller_file in runs:
        label = scenario.name if driver is Driver.CONTROLLER else f"{driver.name.lower()}_{scenario.name}"
        w.say(f"closed loop, {label} ({driver.value}): {scenario.title}, {len(scenario.lines)} line(s), "
              f"{scenario.duration_s:.0f} s sim, {w.describe_pace()}")
        jobs.append(SimJob(SimRun(
            lines=scenario.lines, duration_s=scenario.duration_s, driver=driver, controller_file=controller_file,
            record_bag=w.out / "bags" / f"run_{label}", settle_s=scenario.settle_s, sim={**w.pace, **scenario.sim},
            recorder={"topics": RUN_TOPICS, "record_from_s": RECORD_FROM_S}, live=w.live,
            wall_timeout_s=w.wall_timeout_s(scenario.duration_s) * w.processes, **w.can,
        ), w.out / "logs" / label))
        labels.append(label)
    results = run_jobs(jobs, params_dir=w.params_dir, domain_id=w.domain_id or 0, processes=w.processes,
                       backend=w.backend)
    return [_entry(w, label, scenario, job.run.record_bag, run)
            for label, (scenario, _, _), job, run in zip(labels, runs, jobs, results, strict=True)]


def _entry(w: Workflow, label: str, scenario: Scenario, bag: Path | None, run: ClosedLoopRun) -> dict[str, Any]:
    _require_clean_exit(run, label)
    _require_lockstep(run, label, w)
    if run.score is None:
        raise GraphError(f"{label}: no scored samples (the boat never settled on a line); logs in {w.out / 'logs' / label}")
    s, samples = run.score, run.samples
    figures = w.out / "figures"
    plane = LocalTangentPlane(*ORIGIN_DEG)
    enu = [(*plane.to_enu(ln.start_latitude_deg, ln.start_longitude_deg)[:2], *plane.to_enu(ln.end_latitude_deg, ln.end_longitude_deg)[:2])
           for ln in scenario.lines]
    plots.trajectory(np.array(samples.true_east_m), np.array(samples.true_north_m), enu, figures / f"{label}_trajectory.png",
                     f"{label}: track (Fig. 11/14)")
    plots.cross_track_history(np.array(samples.time_s), np.array(samples.cross_track_m), np.array(samples.true_time_s),
                              np.array(samples.true_cross_track_m), figures / f"{label}_cross_track.png",
                              f"{label}: cross-track on the controlled segments (Fig. 12/15)")
    plots.cross_track_histogram(np.array(samples.cross_track_m), np.array(samples.true_cross_track_m),
                                figures / f"{label}_histogram.png", f"{label}: cross-track distribution (Fig. 13/16)")
    wind = np.array(samples.true_wind_mps)
    speed = np.array(samples.true_speed_mps)
    entry: dict[str, Any] = {
        **{k: getattr(s, k) for k in SCORE_KEYS}, "samples": s.samples, "true_samples": s.true_samples,
        **activity(samples, offset_from_s=scenario.offset_from_s),
        "sim_s": run.sim_s, "wall_s": run.wall_s, "real_time_factor": run.steady_real_time_factor, "bag": str(bag),
        "pace": w.describe_pace(), "lockstep_timeouts": samples.lockstep_timeouts(),
        "warn_diagnostics_while_tracking": len(samples.tracking_diagnostics()),
        "safe_holds_while_tracking": samples.safe_holds_while_tracking(),
        "speed_mean_mps": float(speed.mean()) if speed.size else math.nan,
        "speed_min_mps": float(speed.min()) if speed.size else math.nan,
        "speed_max_mps": float(speed.max()) if speed.size else math.nan,
    }
    if scenario.sim.get("plant.propulsion") == "wing_sail" and wind.size:
        plots.wind_and_speed(np.array(samples.true_all_time_s), wind, speed, figures / f"{label}_wind.png",
                             f"{label}: true wind and boat speed")
        entry.update(wind_mean_mps=float(wind.mean()), wind_min_mps=float(wind.min()), wind_max_mps=float(wind.max()),
                     wind_variation=float((wind.max() - wind.min()) / wind.mean()))
    w.say(f"  {label}: STE mean {s.cross_track_mean_m:+.3f} m std {s.cross_track_std_m:.3f} m; TSE mean "
          f"{s.true_cross_track_mean_m:+.3f} m std {s.true_cross_track_std_m:.3f} m; offset {entry['offset_m']:+.3f} m; "
          f"rudder std {entry['rudder_angle_std_deg']:.2f} deg, {100 * entry['rate_limited_fraction']:.1f} % at the rate "
          f"limit ({run.steady_real_time_factor:.1f}x)")
    return entry


def activity(samples: RunSamples, *, offset_from_s: float | None = None) -> dict[str, float]:
    """The scored run's offset, rudder activity and worst excursion after settling.

    offset_m: mean STE over the scored samples (from `offset_from_s` on when
    given); rudder_angle_std_deg: std of the true rudder angle over the scored
    true states; navigation_error_std_m: std of STE - TSE at the track errors'
    stamps (the GPS error across the line, which the controller cannot see); rate_limited_fraction: share of the scored controller
    commands at the rate limit; worst_cross_track_m / worst_true_cross_track_m:
    the largest |STE| / |TSE| after settling.
    """
    t = np.asarray(samples.time_s)
    ste = np.asarray(samples.cross_track_m)
    tse = np.asarray(samples.true_cross_track_m)
    window = ste if offset_from_s is None else ste[t >= offset_from_s]
    rudder = np.degrees(np.asarray(samples.true_rudder_angle_rad))
    saturated = np.asarray(samples.scored_command_saturated, dtype=bool)
    true_t = np.asarray(samples.true_time_s)
    navigation = ste - np.interp(t, true_t, tse) if ste.size and tse.size else np.array([])
    return {
        "navigation_error_std_m": float(navigation.std()) if navigation.size else math.nan,
        "offset_m": float(window.mean()) if window.size else math.nan,
        "rudder_angle_std_deg": float(rudder.std()) if rudder.size else math.nan,
        "rate_limited_fraction": float(saturated.mean()) if saturated.size else math.nan,
        "worst_cross_track_m": float(np.abs(ste).max()) if ste.size else math.nan,
        "worst_true_cross_track_m": float(np.abs(tse).max()) if tse.size else math.nan,
    }


def speed_comparison(w: Workflow, lqg: ControllerDesign, *, speeds_mps: Sequence[float], ilos: IlosParameters,
                     kinematic_cross_track_max_m: float, paper_cross_track_max_m: float = 0.1,
                     design_speed_mps: float = 2.0, duration_s: float = 150.0, settle_s: float = 60.0) -> dict[str, Any]:
    """Section 3 on the simulated boat: cross-track std against speed per controller (inf: diverged).

    The kinematic designs use `kinematic_cross_track_max_m`: at the paper's
    y_max of eq. (25) (`paper_cross_track_max_m`) they limit-cycle against
    the yaw lag the kinematic model does not have (shown by one more row),
    which is why the paper identifies a model.
    """
    limit = math.radians(25.0)
    invariant_model = discretize(normalized_kinematic_model())

    def invariant(y_max: float) -> ControllerDesign:
        return design_controller(
            invariant_model, rudder_rate_max_rad_s=limit, kind=ControllerKind.KINEMATIC_LQR,
            cross_track_max=normalized_cross_track_max(y_max, design_speed_mps, invariant_model.normalization),
        )

    fixed = design_controller(discretize(kinematic_model(speed_mps=design_speed_mps)),
                              cross_track_max=kinematic_cross_track_max_m, rudder_rate_max_rad_s=limit,
                              kind=ControllerKind.KINEMATIC_LQR)
    controllers = {
        f"kinematic LQR, fixed speed {design_speed_mps:g} m/s, y_max {kinematic_cross_track_max_m:g} m": (fixed, Normalization.NONE),
        f"kinematic LQR, velocity-invariant, y_max {kinematic_cross_track_max_m:g} m": (invariant(kinematic_cross_track_max_m), Normalization.EXACT),
        f"kinematic LQR, velocity-invariant, y_max {paper_cross_track_max_m:g} m": (invariant(paper_cross_track_max_m), Normalization.EXACT),
        f"identified LQG ({lqg_label(lqg)})": (lqg, lqg.model.normalization),
        f"ILOS baseline ({ilos_label(ilos)})": (ilos, Normalization.NONE),
    }
    line = straight_line(ORIGIN_DEG, length_m=5000.0)
    table: dict[str, list[float]] = {}
    for label, (controller, kind) in controllers.items():
        table[label] = []
        for speed in speeds_mps:
            plant = CatamaranPlant(PlantParameters(cruise_speed_mps=speed, seed=17))
            plant.state = replace(plant.state, north_m=2.0)
            table[label].append(cross_track_std_m(
                run_offline(plant, line, _law(controller, kind), duration_s=duration_s,
                            normalization=SpeedNormalization(kind)), settle_s))
        w.say(f"  {label}: " + ", ".join(f"{v:g} m/s {s:.3f}" for v, s in zip(speeds_mps, table[label], strict=True)))
    plots.speed_sweep(np.array(speeds_mps), {k: np.array(v) for k, v in table.items()},
                      w.out / "figures" / "speed_comparison.png")
    return {"speeds_mps": list(speeds_mps), "cross_track_std_m": table}


def lqg_label(design: ControllerDesign) -> str:
    """What the design tool chose: y_max, estimator form, disturbance states, delay margin."""
    p = {**design.model.provenance, **design.provenance}  # a loaded controller file keeps it with its model
    aug = design.augmentation.names if design.augmentation is not None else ()
    margin = (p.get("margins") or {}).get("delay_margin_s")
    return (f"velocity-invariant, y_max {p.get('cross_track_max_m', float('nan')):g} m, {design.form.value} form, "
            f"disturbances {list(aug) or 'none'}" + (f", delay margin {margin:.3f} s" if margin is not None else ""))


def ilos_label(p: IlosParameters) -> str:
    lookahead = f"lookahead {p.lookahead_s:g} s x V" if p.lookahead_s > 0 else f"lookahead {p.lookahead_m:g} m"
    return f"{lookahead}, sigma {p.integral_gain:g}, omega {p.heading_bandwidth_rad_s:g} rad/s, k_d {p.heading_damping_s:g} s"


def _law(design: ControllerDesign | IlosParameters, kind: Normalization) -> Any:
    if isinstance(design, IlosParameters):
        return IlosController(design).step
    controller = LqgController(design)

    def law(e: TrackErrorRecord) -> float:
        return controller.step(measurement(e, normalized=kind is not Normalization.NONE)).rudder_rate_rad_s

    return law


def ilos_parameters(params_dir: Path) -> IlosParameters:
    """The ILOS baseline's settings as `params/ilos_controller.yaml` gives them to the node."""
    values = yaml.safe_load((params_dir / "ilos_controller.yaml").read_text())["/**/ilos_controller"]["ros__parameters"]
    return ilos_parameters_from_settings(values)


TRIM_STEP_DEG = 3.0


def demo_scenarios(*, scenario_s: float = 130.0, trim_step_at_s: float = 50.0) -> list[Scenario]:
    """The demo's scenarios, seeds fixed: trolling at 2 m/s (two lines and a turn), 1.5 and 3 m/s; the wing
    sail in gusty wind (mean 6 m/s); a steady 0.1 m/s cross current; a 3 deg rudder-trim step mid-line.

    The single-line scenarios start 2 m off the line and last `scenario_s`
    (scored from 40 s on); the trim step comes at `trim_step_at_s` and its
    offset is scored from 40 s after it.
    """
    def line(speed_mps: float, duration_s: float) -> list[GeoLine]:
        return [straight_line(ORIGIN_DEG, length_m=speed_mps * duration_s + 100.0)]

    return [
        Scenario("trolling", "trolling motor, 2 m/s, two lines and a turn",
                 back_and_forth(ORIGIN_DEG, length_m=160.0, passes=2), 220.0,
                 {"initial_north_m": 5.0, "plant.seed": 21}),
        Scenario("trolling_1.5", "trolling motor, 1.5 m/s", line(1.5, scenario_s), scenario_s,
                 {"initial_north_m": 2.0, "plant.cruise_speed_mps": 1.5, "plant.seed": 23}),
        Scenario("trolling_3", "trolling motor, 3 m/s", line(3.0, scenario_s), scenario_s,
                 {"initial_north_m": 2.0, "plant.cruise_speed_mps": 3.0, "plant.seed": 24}),
        Scenario("wing", "wing sail, gusty wind (mean 6 m/s)", [straight_line(ORIGIN_DEG, length_m=650.0)], 200.0,
                 {"plant.propulsion": "wing_sail", "plant.seed": 22, "initial_north_m": 5.0}),
        Scenario("current", "trolling motor, 2 m/s, steady 0.1 m/s cross current", line(2.0, scenario_s), scenario_s,
                 {"initial_north_m": 2.0, "plant.current_north_mps": 0.1, "plant.seed": 25}),
        Scenario("trim_step", f"trolling motor, 2 m/s, {TRIM_STEP_DEG:g} deg rudder-trim step at {trim_step_at_s:.0f} s",
                 line(2.0, scenario_s), scenario_s,
                 {"initial_north_m": 2.0, "plant.rudder_trim_step_at_s": trim_step_at_s,
                  "plant.rudder_trim_step_rad": math.radians(TRIM_STEP_DEG), "plant.seed": 26},
                 offset_from_s=trim_step_at_s + 40.0),
    ]


def assess_targets(lqg: Mapping[str, Mapping[str, Any]], ilos: Mapping[str, Mapping[str, Any]],
                   comparison: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The demo's targets for our LQG: each with its figure, its bound, met or not, and by how much it misses."""
    out: list[dict[str, Any]] = []

    def check(target: str, value: float, bound: float, *, strict: bool = False) -> None:
        met = bool(value < bound if strict else value <= bound)
        out.append({"target": target, "value": float(value), "bound": bound, "met": met,
                    "miss": 0.0 if met else float(value - bound)})

    for name in ("trolling", "trolling_1.5", "trolling_3"):
        if name in lqg:
            check(f"{name}: STE std <= 0.10 m", lqg[name]["cross_track_std_m"], 0.10)
            check(f"{name}: |STE mean| <= 0.01 m", abs(lqg[name]["cross_track_mean_m"]), 0.01)
    if "wing" in lqg:
        check("wing: STE std <= 0.20 m", lqg["wing"]["cross_track_std_m"], 0.20)
    for name, entry in lqg.items():
        check(f"{name}: |mean offset| <= 0.02 m", abs(entry["offset_m"]), 0.02)
        check(f"{name}: TSE std / navigation error std <= 1.1",
              entry["true_cross_track_std_m"] / entry["navigation_error_std_m"], 1.1)
        if name in ilos:
            check(f"{name}: STE std minus ILOS's < 0 m", entry["cross_track_std_m"] - ilos[name]["cross_track_std_m"], 0.0,
                  strict=True)
            check(f"{name}: TSE std minus ILOS's < 0 m",
                  entry["true_cross_track_std_m"] - ilos[name]["true_cross_track_std_m"], 0.0, strict=True)
    rows = [v for k, v in comparison["cross_track_std_m"].items() if k.startswith("identified LQG")]
    if rows:
        check(f"no limit cycle from {min(comparison['speeds_mps']):g} to {max(comparison['speeds_mps']):g} m/s: "
              "worst offline STE std <= 0.5 m", max(rows[0]), 0.5)
    return out


ENVELOPE_CONDITIONS = ("slow-1.5-stall-misaligned", "gusty-wing", "misaligned-current-0.1", "noisy-gps-0.3")
"""The demo's envelope table: bench/bench_envelope.py's conditions (each identified on its own boat) flown offline."""
ENVELOPE_CONTENDERS = (("lqg", "LQG, OKID's G (the paper's observer)"), ("lqg_kalman", "LQG, designed Kalman observer"),
                       ("ilos", "ILOS"))
"""Columns of the table, in order: the bench's contender keys (flown with --contenders) and their labels."""


def envelope_table(w: Workflow, *, conditions: Sequence[str] = ENVELOPE_CONDITIONS, seed: int = 1,
                   duration_s: float = 300.0) -> tuple[dict[str, Any], list[str]]:
    """The envelope Monte-Carlo on a few conditions and one seed (bench/bench_envelope.py, offline, `w.processes`
    at a time): its results (envelope.json's) and the table's lines."""
    output = w.out / "envelope" / "envelope.json"
    bench = Path(__file__).resolve().parent.parent / "bench" / "bench_envelope.py"
    cmd = [sys.executable, str(bench), "--conditions", *conditions, "--seeds", str(seed), "--duration-s", f"{duration_s:g}",
           "--processes", str(max(1, w.processes)), "--output", str(output),
           "--contenders", *(key for key, _ in ENVELOPE_CONTENDERS)]
    w.say(f"envelope: {len(conditions)} conditions of params/plants, seed {seed}, {duration_s:g} s each, offline "
          f"(bench/bench_envelope.py)")
    _run("bench_envelope", cmd)
    results: dict[str, Any] = json.loads(output.read_text())
    flown = [(key, label) for key, label in ENVELOPE_CONTENDERS if any(key in c for c in results["conditions"].values())]
    lines = [f"envelope (offline, seed {seed}, {duration_s:g} s, from 2 m off; TSE std / STE std / |TSE mean| in m, "
             f"commands at the rate limit):",
             f"{'condition':<27} " + " ".join(f"{key:>22}" for key, _ in flown)]
    for name, entry in results["conditions"].items():
        cells = []
        for key, _ in flown:
            per = entry.get(key, {})
            if "tse_std_m" not in per or not per["tse_std_m"]:
                cells.append(f"{'refused':>22}")
                continue
            lost = " LOST" if per.get("lost") else ""
            cells.append(f"{per['tse_std_m'][0]:.3f}/{per['ste_std_m'][0]:.3f}/{abs(per['tse_mean_m'][0]):.3f} "
                         f"{100 * per['rate_limited_fraction'][0]:3.0f}%{lost}".rjust(22))
        lines.append(f"{name:<27} " + " ".join(cells))
    lines.append("(" + "; ".join(f"{key}: {label}" for key, label in flown) + ")")
    return results, lines

