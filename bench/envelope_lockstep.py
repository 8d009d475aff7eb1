"""The lockstep subset of the plant-envelope Monte-Carlo: the same conditions through the real node graph.

For each condition the model is identified offline as bench_envelope does
(its identification passes on the condition's boat), the tool's default
design is written as a controller file, and the onboard graph flies the
condition in lockstep (plant_sim with the condition's `plant_variation_file`
and plant overrides, can_bridge over a python-can bus, line_guidance, and
lqg_controller with that file or the ILOS baseline's node), from 2 m off a
straight line, per seed; LQG and ILOS side by side (harness.sweep.run_jobs).
Scored as the offline runs are (bench_envelope.summarize): TSE from the true
state, STE from the GPS, after the settling time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from atlantis_gnc.core.control import LoopStatus, save_controller
from harness.closed_loop import ClosedLoopRun, Driver, SimRun, straight_line
from harness.sweep import SimJob, run_jobs
from harness.workflow import MIN_LOCKSTEP_SPEED

__all__ = ["LOCKSTEP_CONDITIONS", "lockstep_entries", "lockstep_score"]

LOCKSTEP_CONDITIONS = ("slow-1.5-stall-misaligned", "gusty-wing", "misaligned-current-0.1")
"""The conditions flown through the graph: the slow stalling misaligned rudder, the gusty wing and the misaligned
rudder in a current (the offline envelope's hardest for the estimator and the rate limit)."""
LINE_MARGIN_M = 200.0
"""Length of the line beyond what the boat covers in the run at its fastest, m."""
FASTEST_MPS = 5.0
"""Fastest the envelope's boats go (the wing's limit), m/s: sizes the line."""


def _sim_parameters(condition: Any, seed: int, start_off_m: float) -> dict[str, object]:
    """plant_sim parameters for the condition: the preset by name, its plant overrides as plant.* parameters."""
    sim: dict[str, object] = {"lockstep": True, "plant_variation_file": condition.preset, "plant.seed": seed,
                              "initial_north_m": start_off_m}
    sim.update({f"plant.{key}": value for key, value in condition.plant.items()})
    return sim


def lockstep_score(run: ClosedLoopRun) -> dict[str, float | int]:
    """One run's figures over its scored windows (after the SimRun's settle_s; the keys of bench_envelope.score):
    TSE from the true states, STE from the track errors, the controller's commands at the rate limit, and the
    estimator resets after the first (the line's)."""
    s = run.samples
    tse, ste = np.asarray(s.true_cross_track_m, dtype=float), np.asarray(s.cross_track_m, dtype=float)
    saturated = np.asarray(s.scored_command_saturated, dtype=bool)
    resets = max(0, sum(1 for status in s.controller_status if status == int(LoopStatus.RESET)) - 1)
    finite = tse.size > 0 and bool(np.all(np.isfinite(tse)))
    return {"tse_std_m": float(tse.std()) if finite else math.inf, "tse_mean_m": float(tse.mean()) if finite else math.inf,
            "tse_rms_m": float(np.sqrt(np.mean(tse**2))) if finite else math.inf,
            "ste_std_m": float(ste.std()) if ste.size else math.nan, "ste_mean_m": float(ste.mean()) if ste.size else math.nan,
            "rate_limited_fraction": float(saturated.mean()) if saturated.size else math.nan,
            "worst_tse_after_settling_m": float(np.max(np.abs(tse))) if finite else math.inf,
            "estimator_resets": int(resets)}


def lockstep_entries(conditions: Sequence[Any], designs: dict[str, Any], *, seeds: Sequence[int], duration_s: float,
                     settle_s: float, start_off_m: float, out: Path, params_dir: Path,
                     processes: int, summarize: Any) -> dict[str, dict[str, Any]]:
    """{condition name: {"lqg": PER, "ilos": PER}} from lockstep runs; `designs` maps each condition's name to
    its LQG design (as the offline bench made it) or a string saying why there is none."""
    jobs: list[SimJob] = []
    keys: list[tuple[str, str]] = []
    length_m = FASTEST_MPS * duration_s + LINE_MARGIN_M
    line = straight_line((36.8, -121.8), length_m=length_m)
    wall_s = duration_s / MIN_LOCKSTEP_SPEED * 3 * max(1, processes) + 120.0
    for condition in conditions:
        design = designs[condition.name]
        controller_file = None
        if not isinstance(design, str):
            controller_file = Path(save_controller(out / condition.name / "controller.yaml", design))
        for seed in seeds:
            for key, driver in (("lqg", Driver.CONTROLLER), ("ilos", Driver.ILOS)):
                if driver is Driver.CONTROLLER and controller_file is None:
                    continue
                label = f"{condition.name}_{key}_{seed}"
                jobs.append(SimJob(SimRun(lines=[line], duration_s=duration_s, driver=driver, controller_file=controller_file,
                                          settle_s=settle_s, sim=_sim_parameters(condition, seed, start_off_m),
                                          wall_timeout_s=wall_s), out / "logs" / label))
                keys.append((condition.name, key))
    runs = run_jobs(jobs, params_dir=params_dir, domain_id=60, processes=processes)
    scores: dict[tuple[str, str], list[dict[str, float | int]]] = {}
    for (name, key), run in zip(keys, runs, strict=True):
        scores.setdefault((name, key), []).append(lockstep_score(run))
    entries: dict[str, dict[str, Any]] = {}
    for condition in conditions:
        entry: dict[str, Any] = {}
        for key in ("lqg", "ilos"):
            if (condition.name, key) in scores:
                entry[key] = summarize(scores[(condition.name, key)])
            elif key == "lqg":
                entry[key] = {"refused": designs[condition.name], "runs": 0, "lost": 0}
        entries[condition.name] = entry
    return entries
