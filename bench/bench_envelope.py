"""Benchmark: the plant-envelope Monte-Carlo, offline on the core simulator, no ROS.

For each condition (a preset of params/plants/ at a speed) the whole chain
runs on that condition's boat: the identification pilot (section 5.1)
drives it at 1.5, 2.5 and 3.5 m/s (500 m each, its own rudder, sensors,
lags, latency and current; the trolling motor), OKID (p = 80) + ERA/DC give
an order-4 EXACT model, atlantis-design's defaults design on it (the
paper's observer, OKID's G: "lqg"), and so does its robust design with the
Kalman observer of params/design/design.yaml ("lqg_kalman"), and the same with
the GPS-error state (core.control.disturbance's gps_error, "lqg_gps"); each, and the
ILOS baseline of params/ilos_controller.yaml ("ilos"), then flies the
condition from 2 m off a straight line for --duration-s, per seed. The LQGs
fly through core.control.control_loop.ControlLoop (the lqg_controller
node's logic: innovation gate, resets, failsafes), so `estimator_resets`
counts its resets by the innovation gate.

    python3 scripts/atlantis.py bench envelope                     # the quick subset (3 conditions x 2 seeds x 300 s)
    python3 scripts/atlantis.py bench envelope -- --full           # every condition x 5 seeds, and the lockstep subset
    python3 scripts/atlantis.py bench envelope -- --lockstep --seeds 1   # the quick subset and the lockstep one
    python3 scripts/atlantis.py bench envelope -- --seeds 1 2 3 --conditions nominal-2 gusty-wing

Writes out/bench/envelope.json (and out/bench/figures/envelope.png: TSE std per condition)::

    {"conditions": {NAME: {"plant": {...}, "lqg": PER, "lqg_kalman": PER, "lqg_gps": PER,
                           "ilos": PER}},
     "lockstep": {NAME: {"lqg": PER, "ilos": PER}}, "settings": {...}}

The lockstep subset (bench/envelope_lockstep.py: LOCKSTEP_CONDITIONS through
the real node graph, the tool's default design and the ILOS node side by
side) runs with --lockstep or --full, on --lockstep-seeds (default the first two
evaluation seeds).

PER holds per-seed lists tse_std_m, tse_mean_m, tse_rms_m, ste_std_m, ste_mean_m,
rate_limited_fraction, worst_tse_after_settling_m, estimator_resets and the
counts runs and lost (a run is lost when |TSE| exceeds 2 m after settling,
60 s). TSE is the true cross-track (the boat on the line), STE the measured
one (the GPS's); tse_rms_m = sqrt(mean TSE^2) counts the offset a slow estimation error
holds over a run, which the std does not (the GPS-error state's error is that slow). Evaluation
seeds 1-5; the GPS-error state's settings were chosen on seeds 91-93 (--design-config and
--contenders are for such tuning runs).
"""

from __future__ import annotations

import os

# single-threaded BLAS unless asked otherwise (before numpy, inherited by the cells' processes; bench/cells.py)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass, replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cells import add_options, cells  # noqa: E402
from envelope_lockstep import LOCKSTEP_CONDITIONS, lockstep_entries  # noqa: E402

from atlantis_gnc.core.control import (  # noqa: E402
    ControlInput,
    ControllerDesign,
    ControllerKind,
    ControlLoop,
    EstimatorForm,
    IlosController,
    IlosParameters,
    ilos_parameters_from_settings,
)
from atlantis_gnc.core.design import DesignConfig, load_design_config  # noqa: E402
from atlantis_gnc.core.identification import IdentificationPilot, PilotParameters, identify  # noqa: E402
from atlantis_gnc.core.model import IoRecord, Normalization, SpeedNormalization, StateSpaceModel  # noqa: E402
from atlantis_gnc.core.navigation import GeoLine, LocalTangentPlane, TrackError  # noqa: E402
from atlantis_gnc.tools.design import (  # noqa: E402
    DEFAULT_MIN_CROSS_TRACK_MAX_M,
    MARGIN_GRID_M,
    default_cross_track_max,
    default_disturbances,
    robust_cross_track_max,
)
from atlantis_sim.core.envelope import PlantPreset, apply_plant_overrides, load_plant_variation  # noqa: E402
from atlantis_sim.core.offline import OfflineRun, run_offline  # noqa: E402
from harness.paths import PARAMS  # noqa: E402

ORIGIN_DEG = (36.8, -121.8)
RATE_LIMIT = math.radians(25.0)
SETTLE_S = 60.0
CELL_BOUND_S = 900.0
"""Bound on one condition's job per seed of 300 s (identification, designs, three contenders), s."""
LOST_M = 2.0
START_OFF_M = 2.0
IDENTIFICATION_SPEEDS_MPS = (1.5, 2.5, 3.5)
EVALUATION_SEEDS = (1, 2, 3, 4, 5)
Law = Callable[[TrackError], float]


@dataclass(frozen=True)
class Condition:
    """A preset of params/plants/ at a speed (the wing presets: the wing's own speed)."""

    name: str
    preset: str
    plant: dict[str, Any]

    def load(self) -> PlantPreset:
        preset = load_plant_variation(PARAMS / "plants" / f"{self.preset}.yaml")
        return replace(preset, plant=apply_plant_overrides(preset.plant, self.plant, source=self.name))


CONDITIONS = (
    Condition("nominal-2", "nominal", {"cruise_speed_mps": 2.0}),
    Condition("slow-1.5-stall-misaligned", "stall-misaligned", {"cruise_speed_mps": 1.5}),
    Condition("gusty-wing", "gusty-wing", {}),
    Condition("fast-3.5-lazy-yaw", "lazy-yaw", {"cruise_speed_mps": 3.5}),
    Condition("noisy-gps-0.3", "noisy-gps", {}),
    Condition("strong-rudder-1.4", "strong-rudder", {}),
    Condition("weak-rudder-0.6", "weak-rudder", {}),
    Condition("cross-current", "cross-current", {}),
    Condition("latency-60", "latency-60", {}),
    Condition("rtk-trolling-2", "rtk", {"cruise_speed_mps": 2.0}),
    Condition("misaligned-current-0.1", "stall-misaligned", {"cruise_speed_mps": 2.0, "current_north_mps": 0.1}),
    Condition("long-correlation", "long-correlation", {"cruise_speed_mps": 2.0}),
    Condition("tuning-mid", "tuning-mid", {"cruise_speed_mps": 2.0}),
)
QUICK = ("nominal-2", "slow-1.5-stall-misaligned", "gusty-wing")
CONTENDERS = ("lqg", "lqg_kalman", "lqg_gps", "ilos")


def ilos_parameters() -> IlosParameters:
    """The ILOS baseline's settings as params/ilos_controller.yaml gives them to the node (as the demo's)."""
    values = yaml.safe_load((PARAMS / "ilos_controller.yaml").read_text())["/**/ilos_controller"]["ros__parameters"]
    return ilos_parameters_from_settings(values)


def east_line(length_m: float = 5000.0) -> GeoLine:
    lat, lon, _ = LocalTangentPlane(*ORIGIN_DEG).to_geodetic(length_m, 0.0)
    return GeoLine(1, *ORIGIN_DEG, lat, lon)


def identified_model(condition: Condition, *, seed: int, p: int = 80) -> StateSpaceModel:
    """Order-4 EXACT model from pilot passes on the condition's boat (trolling motor) at 1.5, 2.5, 3.5 m/s."""
    norm = SpeedNormalization(Normalization.EXACT)
    base = condition.load()
    records = []
    for i, v in enumerate(IDENTIFICATION_SPEEDS_MPS):
        preset = replace(base, plant=replace(base.plant, propulsion=type(base.plant.propulsion)("trolling_motor"),
                                             cruise_speed_mps=v))
        plant = preset.build(seed=seed + i)
        pilot = IdentificationPilot(PilotParameters(seed=seed + i))
        clock = itertools.count()

        def law(e: TrackError, pilot: IdentificationPilot = pilot, clock: itertools.count[int] = clock) -> float:
            return pilot.command(next(clock) * 0.2, e.cross_track_m, e.azimuth_error_rad, e.rudder_angle_rad)

        run = run_offline(plant, east_line(), law, duration_s=2 * 250.0 / v, normalization=norm)
        yn, psin = norm.normalize(run.cross_track_m, run.azimuth_error_rad, run.speed_mps)
        records.append(IoRecord(u=run.command_rad_s[:, None], y=np.column_stack([yn, psin, run.rudder_angle_rad]),
                                dt_s=0.2, name=f"pass_{v:g}mps"))
    return identify(records, p=p, order=4, normalization=Normalization.EXACT).model


def designs(model: StateSpaceModel, config: DesignConfig, chosen: tuple[str, ...] = ("lqg", "lqg_kalman", "lqg_gps")
            ) -> dict[str, ControllerDesign | str]:
    """The tool's design with OKID's G (the paper's observer, --observer okid) and its robust designs with the
    Kalman observer (the tool's default), without the GPS-error state and with it (whatever the configuration
    says), or why none."""
    out: dict[str, ControllerDesign | str] = {}
    spec = default_disturbances(2.0)
    if "lqg" in chosen:
        try:
            out["lqg"] = default_cross_track_max(
                model, kind=ControllerKind.LQG, design_speed_mps=2.0, rudder_rate_max_rad_s=RATE_LIMIT,
                form=EstimatorForm.CURRENT, disturbances=spec,
                grid_m=[y for y in MARGIN_GRID_M if y >= DEFAULT_MIN_CROSS_TRACK_MAX_M])[1]
        except Exception as exc:  # the tool refuses: said in the results
            out["lqg"] = f"refused: {exc}"
    for key, gps in (("lqg_kalman", False), ("lqg_gps", True)):
        if key not in chosen:
            continue
        kalman = replace(config, kalman=replace(config.kalman, gps_error_state=gps))
        try:
            out[key] = robust_cross_track_max(model, kalman, observer="kalman", design_speed_mps=2.0,
                                              rudder_rate_max_rad_s=RATE_LIMIT,
                                              rudder_angle_max_rad=config.kalman.rudder_angle_max_rad,
                                              form=EstimatorForm.CURRENT, disturbances=spec)[1]
        except Exception as exc:
            out[key] = f"refused: {exc}"
    return out


def loop_law(design: ControllerDesign, frozen: list[bool] | None = None) -> tuple[Law, ControlLoop]:
    """The lqg_controller node's logic on the offline loop's track errors (stamps from the GNC period); each
    step's `disturbances_frozen` is appended to `frozen`."""
    loop = ControlLoop(design)
    clock = itertools.count()

    def law(e: TrackError) -> float:
        stamp = next(clock) * 200_000_000
        c = ControlInput.from_track_error(e, stamp, line_id=1, normalization=int(Normalization.EXACT))
        d = loop.step(c, stamp)
        if frozen is not None:
            last = loop.controller.last
            frozen.append(bool(last is not None and last.disturbances_frozen))
        return 0.0 if d is None else d.rudder_rate_rad_s

    return law, loop


def score(run: OfflineRun, resets: int, loop: ControlLoop | None = None,
          frozen: list[bool] | None = None) -> dict[str, float | int | None]:
    """One run's figures after settling; with the LQG's loop, also the fraction of those steps whose disturbance
    estimates were frozen and the final rudder-trim estimate (deg; None without a trim state)."""
    keep = run.time_s >= SETTLE_S
    tse, ste = run.true_cross_track_m[keep], run.cross_track_m[keep]
    finite = bool(np.all(np.isfinite(tse)))
    return {"tse_std_m": float(tse.std()) if finite else math.inf, "tse_mean_m": float(tse.mean()) if finite else math.inf,
            "tse_rms_m": float(np.sqrt(np.mean(tse**2))) if finite else math.inf,
            "ste_std_m": float(ste.std()), "ste_mean_m": float(ste.mean()),
            "rate_limited_fraction": float(np.mean(np.abs(run.command_rad_s[keep]) >= RATE_LIMIT * 0.999)),
            "worst_tse_after_settling_m": float(np.max(np.abs(tse))) if finite else math.inf,
            "estimator_resets": int(resets), **_estimator_figures(run, loop, frozen)}


def _estimator_figures(run: OfflineRun, loop: ControlLoop | None, frozen: list[bool] | None) -> dict[str, float | None]:
    if loop is None or frozen is None:
        return {}
    steady = np.asarray(frozen, dtype=bool)[-int(np.sum(run.time_s >= SETTLE_S)):] if frozen else np.zeros(0, bool)
    trim = loop.controller.disturbance_estimates.get("rudder_trim")
    return {"disturbances_frozen_fraction": float(steady.mean()) if steady.size else 0.0,
            "rudder_trim_estimate_deg": None if trim is None else math.degrees(trim)}


def summarize(scores: list[dict[str, float | int | None]]) -> dict[str, Any]:
    """PER of the issue's schema: per-seed lists of each figure, and the counts runs and lost (|TSE| > 2 m after
    settling)."""
    per: dict[str, Any] = {name: [s[name] for s in scores] for name in (scores[0] if scores else {})}
    per["runs"] = len(scores)
    per["lost"] = int(sum(s["worst_tse_after_settling_m"] > LOST_M for s in scores))
    return per


def fly(condition: Condition, law: Law, seed: int, duration_s: float, normalization: Normalization) -> OfflineRun:
    plant = condition.load().build(seed=seed)
    plant.state = replace(plant.state, north_m=START_OFF_M)
    return run_offline(plant, east_line(), law, duration_s=duration_s, normalization=SpeedNormalization(normalization))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="every condition, seeds 1-5")
    parser.add_argument("--conditions", nargs="*", choices=[c.name for c in CONDITIONS])
    parser.add_argument("--seeds", type=int, nargs="*", help="evaluation seeds (default 1 2; --full: 1-5)")
    parser.add_argument("--duration-s", type=float, default=300.0)
    parser.add_argument("--output", type=Path, default=ROOT / "out" / "bench" / "envelope.json")
    parser.add_argument("--design-config", type=Path, default=PARAMS / "design" / "design.yaml",
                        help="design configuration of the Kalman designs (default params/design/design.yaml)")
    parser.add_argument("--contenders", nargs="*", choices=list(CONTENDERS), default=list(CONTENDERS),
                        help="the contenders flown (default all)")
    parser.add_argument("--plot-only", action="store_true", help="only draw figures/envelope.png from --output")
    parser.add_argument("--lockstep-seeds", type=int, nargs="*",
                        help="seeds of the lockstep subset (default: the first two of --seeds)")
    parser.add_argument("--lockstep", action="store_true",
                        help=f"also fly {', '.join(LOCKSTEP_CONDITIONS)} through the node graph in lockstep (with --full: always)")
    add_options(parser)
    args = parser.parse_args(argv)
    figure = args.output.parent / "figures" / "envelope.png"
    if not args.plot_only and args.duration_s <= SETTLE_S:
        parser.error(f"--duration-s must be longer than the settling time ({SETTLE_S:g} s); found {args.duration_s:g}")
    if args.plot_only:
        print(f"wrote {plot(json.loads(args.output.read_text()), figure)}")
        return 0
    names = args.conditions or ([c.name for c in CONDITIONS] if args.full else list(QUICK))
    seeds = args.seeds or (list(EVALUATION_SEEDS) if args.full else [1, 2])
    results: dict[str, Any] = {"conditions": {}, "settings": {
        "duration_s": args.duration_s, "settle_s": SETTLE_S, "lost_m": LOST_M, "start_off_m": START_OFF_M, "seeds": seeds,
        "loop": "atlantis_sim.core.offline.run_offline; LQGs through core.control.control_loop.ControlLoop",
        "backend": args.backend, "design_config": str(args.design_config), "contenders": args.contenders}}
    started = time.monotonic()
    chosen = [c.name for c in CONDITIONS if c.name in names]
    with cells(parser, args) as runner:
        values = runner.map(condition_cell, [(name, seeds, args.duration_s, str(args.design_config), tuple(args.contenders))
                                             for name in chosen], labels=chosen,
                            bound_s=CELL_BOUND_S * len(seeds) * args.duration_s / 300.0)
    for name, value in zip(chosen, values, strict=True):
        if value is not None:
            entry, lines = value
            print("\n".join(lines), flush=True)
            results["conditions"][name] = entry
    if args.lockstep or args.full:
        results["settings"]["lockstep_seeds"] = lockstep_seeds = args.lockstep_seeds or seeds[:2]
        results["settings"]["lockstep_design"] = "the tool's default (params/design/design.yaml's observer)"
        results["lockstep"] = lockstep(lockstep_seeds, args.duration_s, args.output.parent / "envelope_lockstep",
                                       processes=args.processes)
        for name, entry in results["lockstep"].items():
            for key, per in entry.items():
                print(_line(f"{name} (lockstep)", key, per), flush=True)
    results["settings"]["wall_s"] = round(time.monotonic() - started, 1)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=1, default=float))
    print(f"wrote {args.output} and {plot(results, figure)}")
    return runner.exit_code()


def lockstep(seeds: list[int], duration_s: float, out: Path, *, processes: int) -> dict[str, dict[str, Any]]:
    """The lockstep subset: each condition's model identified offline, the tool's default design (the offline
    contender of design.yaml's observer: lqg_kalman for kalman, lqg for okid) as "lqg", flown in the graph beside
    the ILOS node."""
    config = load_design_config(PARAMS / "design" / "design.yaml")
    conditions = [c for c in CONDITIONS if c.name in LOCKSTEP_CONDITIONS]
    key = "lqg_kalman" if config.observer == "kalman" else "lqg"
    made = {c.name: designs(identified_model(c, seed=1000), config, (key,))[key] for c in conditions}
    return lockstep_entries(conditions, made, seeds=seeds, duration_s=duration_s, settle_s=SETTLE_S,
                            start_off_m=START_OFF_M, out=out, params_dir=PARAMS, processes=max(1, processes),
                            summarize=summarize)


def _line(name: str, key: str, per: dict[str, Any]) -> str:
    """One printed line of a contender's PER."""
    if "refused" in per:
        return f"{name:28s} {key:11s} {per['refused']}"
    return (f"{name:28s} {key:11s} TSE std {np.mean(per['tse_std_m']):.3f} "
            f"[{min(per['tse_std_m']):.3f}-{max(per['tse_std_m']):.3f}] m, TSE mean {np.mean(per['tse_mean_m']):+.3f} m, "
            f"TSE rms {np.mean(per['tse_rms_m']):.3f} m, STE std {np.mean(per['ste_std_m']):.3f} m, rate-limited {np.mean(per['rate_limited_fraction']):.3f}, "
            f"resets {int(sum(per['estimator_resets']))}, lost {per['lost']}/{per['runs']}"
            + (f", frozen {np.mean(per['disturbances_frozen_fraction']):.3f}" if "disturbances_frozen_fraction" in per else ""))


def condition_cell(item: tuple[str, list[int], float, str, tuple[str, ...]]) -> tuple[dict[str, Any], list[str]]:
    """One condition of the envelope (a job of the sweep interface): identify on its boat, design, fly every
    contender on every seed; its entry of envelope.json and the lines to print."""
    name, seeds, duration_s, config_path, chosen = item
    condition = next(c for c in CONDITIONS if c.name == name)
    config = load_design_config(config_path)
    ilos = ilos_parameters()
    lines: list[str] = []
    preset = condition.load()
    model = identified_model(condition, seed=1000)
    entry: dict[str, Any] = {"plant": {"preset": condition.preset, **preset.to_dict()["plant"],
                                       **preset.to_dict()["variation"], **{k: v for k, v in condition.plant.items()}}}
    contenders: dict[str, ControllerDesign | str | None] = {}
    for key, design in designs(model, config, chosen).items():
        if isinstance(design, str):
            contenders[key] = design
        else:
            contenders[key] = design
            entry[f"{key}_design"] = {"cross_track_max_m": _y_max(design), "observer": "okid" if key == "lqg" else "kalman",
                                      "disturbances": [] if design.augmentation is None else list(design.augmentation.names)}
    if "ilos" in chosen:
        contenders["ilos"] = None
    for key, design in contenders.items():
        if isinstance(design, str):
            entry[key] = {"refused": design, "runs": 0, "lost": 0}
            lines.append(_line(condition.name, key, entry[key]))
            continue
        scores = []
        for seed in seeds:
            if design is None:
                run = fly(condition, IlosController(ilos).step, seed, duration_s, Normalization.NONE)
                scores.append(score(run, 0))
                continue
            frozen: list[bool] = []
            law, loop = loop_law(design, frozen)
            scores.append(score(fly(condition, law, seed, duration_s, Normalization.EXACT), loop.counters.gate_resets,
                                loop, frozen))
        entry[key] = summarize(scores)
        lines.append(_line(condition.name, key, entry[key]))
    return entry, lines


def plot(results: dict[str, Any], path: Path) -> Path:
    """TSE std per condition and controller (mean over the seeds, the spread as error bars), lost runs marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results["conditions"])
    keys = [k for k in ("lqg", "lqg_kalman", "lqg_gps", "ilos") if any(k in results["conditions"][n] for n in names)]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(names)), 4.5))
    width = 0.8 / max(1, len(keys))
    for j, key in enumerate(keys):
        means, spreads, lost = [], [], []
        for n in names:
            per = results["conditions"][n].get(key, {})
            values = np.asarray(per.get("tse_std_m", [np.nan]), dtype=float)
            means.append(float(np.mean(values)))
            spreads.append(float(np.std(values)))
            lost.append(int(per.get("lost", 0)))
        x = np.arange(len(names)) + (j - (len(keys) - 1) / 2) * width
        ax.bar(x, means, width, yerr=spreads, capsize=2, label=key)
        for xi, mi, li in zip(x, means, lost, strict=True):
            if li:
                ax.annotate(f"{li} lost", (xi, mi), ha="center", va="bottom", fontsize=7, color="C3")
    ax.set_xticks(np.arange(len(names)), names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("TSE std after settling [m]")
    ax.set_title(f"plant envelope, seeds {results['settings'].get('seeds')}, {results['settings'].get('duration_s')} s")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _y_max(design: ControllerDesign) -> float | None:
    """The Bryson y_max of a design (m at the design speed, EXACT: y_max_n V^2)."""
    if design.weights is None:
        return None
    return round(float(design.weights.output_max[0]) * 2.0 ** design.model.normalization.cross_track_power, 4)


if __name__ == "__main__":
    raise SystemExit(main())
