"""The envelope Monte-Carlo (bench/bench_envelope.py): its conditions load from the presets, the
issue's schema is what it writes, a run is lost past 2 m, and the LQG flies through the controller's own loop with
its gate resets counted."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from atlantis_gnc.core.control import EstimatorForm, design_controller
from atlantis_gnc.core.model import Normalization, load_model
from atlantis_gnc.tools.design import default_disturbances, normalized_cross_track_max
from atlantis_sim.core.offline import OfflineRun

ROOT = Path(__file__).resolve().parent.parent
PER_KEYS = {"tse_std_m", "tse_mean_m", "tse_rms_m", "ste_std_m", "ste_mean_m", "rate_limited_fraction", "worst_tse_after_settling_m",
            "estimator_resets", "runs", "lost"}


@pytest.fixture(scope="module")
def bench():
    if str(ROOT / "bench") not in sys.path:  # as `python bench/bench_envelope.py` has it: bench/cells.py beside it
        sys.path.insert(0, str(ROOT / "bench"))
    spec = importlib.util.spec_from_file_location("bench_envelope", ROOT / "bench" / "bench_envelope.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_envelope"] = module
    spec.loader.exec_module(module)
    return module


def _run(tse: np.ndarray) -> OfflineRun:
    t = np.arange(tse.size) * 0.2
    zeros = np.zeros_like(t)
    return OfflineRun(time_s=t, cross_track_m=tse + 0.1, true_cross_track_m=tse, azimuth_error_rad=zeros,
                      rudder_angle_rad=zeros, speed_mps=zeros + 2.0, command_rad_s=zeros)


def test_the_conditions_cover_the_envelope_and_load(bench):
    names = [c.name for c in bench.CONDITIONS]
    assert len(names) == len(set(names)) >= 8 and set(bench.QUICK) <= set(names) and len(bench.QUICK) >= 3
    presets = {c.name: c.load() for c in bench.CONDITIONS}
    assert presets["slow-1.5-stall-misaligned"].plant.cruise_speed_mps == 1.5
    assert math.isfinite(presets["slow-1.5-stall-misaligned"].variation.rudder_stall_angle_rad)
    assert presets["latency-60"].command_latency_s == 0.06


def test_a_run_is_lost_past_two_metres_after_settling_and_the_schema_is_the_issues(bench):
    calm = np.full(1500, 0.1)
    early = calm.copy()
    early[100] = 5.0  # before settling (60 s): not lost
    late = calm.copy()
    late[1000] = -2.5
    per = bench.summarize([bench.score(_run(x), resets) for x, resets in ((calm, 0), (early, 0), (late, 2))])
    assert set(per) == PER_KEYS
    assert per["runs"] == 3 and per["lost"] == 1 and per["estimator_resets"] == [0, 0, 2]
    assert per["tse_mean_m"][0] == pytest.approx(0.1) and per["ste_mean_m"][0] == pytest.approx(0.2)
    assert per["tse_rms_m"][0] == pytest.approx(0.1) and per["tse_std_m"][0] == pytest.approx(0.0, abs=1e-12)
    assert per["worst_tse_after_settling_m"] == pytest.approx([0.1, 0.1, 2.5])


def test_the_lqg_flies_the_nominal_condition_through_the_control_loop(bench):
    model = load_model(ROOT / "bench" / "bench_control_model.yaml")
    design = design_controller(model, cross_track_max=normalized_cross_track_max(0.3, 2.0, model.normalization),
                               rudder_rate_max_rad_s=math.radians(25.0), form=EstimatorForm.CURRENT,
                               disturbances=default_disturbances(2.0))
    frozen: list[bool] = []
    law, loop = bench.loop_law(design, frozen)
    condition = next(c for c in bench.CONDITIONS if c.name == "nominal-2")
    run = bench.fly(condition, law, 1, 90.0, Normalization.EXACT)
    s = bench.score(run, loop.counters.gate_resets, loop, frozen)
    assert loop.counters.steps == run.time_s.size == len(frozen) == 450
    assert s["worst_tse_after_settling_m"] < 1.5 and s["estimator_resets"] == 0
    assert all(frozen[:150]) and s["disturbances_frozen_fraction"] == 0.0  # frozen only while settling after the start
    assert s["rudder_trim_estimate_deg"] != 0.0


def test_the_lockstep_subset_flies_envelope_conditions_as_plant_sim_parameters(bench):
    import envelope_lockstep as lockstep

    from atlantis_sim.core.plant import PlantParameters

    conditions = {c.name: c for c in bench.CONDITIONS}
    assert len(lockstep.LOCKSTEP_CONDITIONS) >= 3 and set(lockstep.LOCKSTEP_CONDITIONS) <= set(conditions)
    for name in lockstep.LOCKSTEP_CONDITIONS:
        sim = lockstep._sim_parameters(conditions[name], 7, 2.0)
        assert sim["plant_variation_file"] == conditions[name].preset and sim["plant.seed"] == 7 and sim["lockstep"]
        fields = {key.removeprefix("plant.") for key in sim if key.startswith("plant.")}
        assert fields <= set(PlantParameters.__dataclass_fields__), fields


def test_a_lockstep_run_is_scored_on_its_scored_samples(bench):
    import envelope_lockstep as lockstep

    from harness.closed_loop import ClosedLoopRun
    from harness.run_monitor import RunSamples

    samples = RunSamples(time_s=[60.0, 60.2, 60.4], cross_track_m=[0.1, 0.3, 0.2], true_time_s=[60.0, 60.2, 60.4],
                         true_cross_track_m=[0.0, -2.5, 0.5], scored_command_saturated=[True, False, False, False],
                         controller_status=[2, 0, 0, 2, 0])  # the line's reset, then one by the gate
    run = ClosedLoopRun(score=None, samples=samples, exit_codes={}, wall_s=1.0, sim_s=61.0, steady_real_time_factor=5.0)
    s = lockstep.lockstep_score(run)
    assert s["worst_tse_after_settling_m"] == 2.5 and s["estimator_resets"] == 1
    assert s["rate_limited_fraction"] == 0.25 and s["ste_mean_m"] == pytest.approx(0.2)
    assert s["tse_rms_m"] == pytest.approx(math.sqrt((2.5**2 + 0.5**2) / 3))
    per = bench.summarize([s])
    bench._line("a condition (lockstep)", "lqg", per)  # printable as the offline PER
    assert per["lost"] == 1 and per["runs"] == 1
