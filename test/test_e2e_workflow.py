"""End to end across processes: plant_sim and can_bridge on a udp_multicast CAN bus, line_guidance,
lqg_controller or the identification pilot, and the recorder, over DDS, in lockstep.

A shortened version of the demo: fails when a node dies, a bag cannot be
read, identification or design fails, the cross-track figures miss their
targets, the simulator had to go on without a command, or two runs of the
same closed loop, one of them beside CPU burners, differ in any figure.
"""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from rosbags.rosbag2 import Reader

from atlantis_gnc.core.control import (
    ControllerKind,
    design_controller,
    discretize,
    load_controller,
    normalized_kinematic_model,
    save_controller,
)
from atlantis_gnc.core.model import load_model
from harness.closed_loop import SimRun, back_and_forth, run_sim, straight_line
from harness.paths import PARAMS
from harness.pytest_plugin import started_node_pids, still_running
from harness.workflow import (
    ORIGIN_DEG,
    SCORE_KEYS,
    Workflow,
    closed_loop,
    design,
    identification_runs,
    identify_model,
)

pytestmark = pytest.mark.e2e
NODES = {"can_bridge", "line_guidance", "lqg_controller", "plant_sim", "recorder"}


@pytest.fixture
def env(e2e_env, monkeypatch):
    for key, value in e2e_env.items():
        monkeypatch.setenv(key, value)
    return e2e_env


def test_kinematic_lqr_holds_the_line_through_the_can_bridge(env, tmp_path):
    model = discretize(normalized_kinematic_model())
    controller = save_controller(tmp_path / "controller.yaml", design_controller(
        model, cross_track_max=0.6 / 4.0, rudder_rate_max_rad_s=math.radians(25), kind=ControllerKind.KINEMATIC_LQR))
    run = run_sim(SimRun(
        lines=[straight_line(ORIGIN_DEG, length_m=600.0)], duration_s=120.0, controller_file=controller,
        record_bag=tmp_path / "bag", settle_s=40.0, sim={"initial_north_m": 3.0, "plant.seed": 2},
        wall_timeout_s=150.0,
    ), params_dir=PARAMS, log_dir=tmp_path / "logs", domain_id=int(env["ROS_DOMAIN_ID"]))
    assert run.exit_codes == dict.fromkeys(NODES, 0)
    s = run.score
    assert s is not None and s.samples > 200 and s.true_samples > 400
    # The kinematic LQR (y_max 0.6 m) against the lagging plant, in lockstep: STE std 0.145 m (seed 2); open
    # loop drifts metres. With the 0.36 m GPS error TSE stays under 1 m.
    assert abs(s.cross_track_mean_m) < 0.1 and s.cross_track_std_m < 0.25
    assert abs(s.true_cross_track_mean_m) < 1.0 and s.true_cross_track_std_m < 1.0
    assert run.samples.command_modes.count(0) > 200  # MODE_CONTROL commands went through the bridge to the rudder
    # a healthy lockstep run: every GNC step got its command, and the bridge saw nothing wrong while tracking
    assert run.samples.lockstep_timeouts() == 0
    assert run.samples.tracking_diagnostics() == [] and run.samples.safe_holds_while_tracking() == 0
    with Reader(tmp_path / "bag") as reader:
        topics = {c.topic: c for c in reader.connections}
        assert reader.message_count > 1000
        assert "cross_track_m" in topics["/atlantis/track_error"].msgdef.data  # our definitions are in the bag


def test_without_a_shared_bus_plant_and_bridge_run_in_one_process_on_the_virtual_bus(env, tmp_path):
    model = discretize(normalized_kinematic_model())
    controller = save_controller(tmp_path / "controller.yaml", design_controller(
        model, cross_track_max=0.6 / 4.0, rudder_rate_max_rad_s=math.radians(25), kind=ControllerKind.KINEMATIC_LQR))
    run = run_sim(SimRun(
        lines=[straight_line(ORIGIN_DEG, length_m=400.0)], duration_s=80.0, controller_file=controller, settle_s=30.0,
        sim={"initial_north_m": 2.0}, can_interface="virtual", can_channel="e2e",
        wall_timeout_s=90.0,
    ), params_dir=PARAMS, log_dir=tmp_path / "logs", domain_id=int(env["ROS_DOMAIN_ID"]))
    assert run.exit_codes == {"line_guidance": 0, "lqg_controller": 0, "sim_with_bridge": 0}
    assert run.score is not None and run.score.samples > 150 and run.score.cross_track_std_m < 0.3
    assert run.samples.lockstep_timeouts() == 0


def shortened_workflow(out: Path, domain_id: int) -> tuple[Any, Path, dict[str, Any]]:
    """Identification passes -> bag -> identify -> design -> LQG line following; the model, the controller file and
    the run's entry."""
    w = Workflow(out=out, params_dir=PARAMS, domain_id=domain_id, log=lambda s: None)
    bags = identification_runs(w, [2.5], length_m=200.0, passes=3)
    model_file = identify_model(w, bags, order=None, observer_order=40)
    model = load_model(model_file, require_observer=True)
    assert [str(b.resolve()) for b in bags] == model.provenance["bags"]
    # One speed and three passes give a weaker model than the demo's three speeds: on it the tool's default
    # design is refused (no y_max from 0.3 m keeps one period of delay margin); the rudder-trim state and a
    # 10 deg rudder-angle cost keep 0.30 s (offline from 3 m: STE std 0.15 m). On it no design comes back from
    # 5 m against the rate limit and the stops (core.design.large_signal); the run starts 3 m off, so that is the check.
    controller_file = design(w, model_file, options=["--disturbances", "rudder_trim", "--rudder-angle-max-deg", "10",
                                                     "--return-from-m", "2", "3"])
    load_controller(controller_file)
    return model, controller_file, workflow_closed_loop(w, controller_file)


def workflow_closed_loop(w: Workflow, controller_file: Path) -> dict[str, Any]:
    """The workflow's scored line following on `controller_file`: one pass of 200 m from 3 m off, 110 s."""
    return closed_loop(w, "trolling", controller_file, back_and_forth(ORIGIN_DEG, length_m=200.0, passes=1),
                       duration_s=110.0, sim={"initial_north_m": 3.0, "plant.seed": 5}, settle_s=30.0)


@contextmanager
def cpu_burners(count: int = 2) -> Iterator[None]:
    """`count` processes spinning on the CPU beside the block, as on a busy laptop or a shared CI runner."""
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        yield
    finally:
        for p in burners:
            p.kill()
            p.wait()


@pytest.fixture(scope="module")
def idle_workflow(e2e_namespace, tmp_path_factory):
    """The shortened workflow on the machine as the suite leaves it: its folder, the model, the controller file and
    the run's entry (each run in a DDS domain of its own: harness.closed_loop.run_domain)."""
    out = tmp_path_factory.mktemp("idle")
    model, controller_file, entry = shortened_workflow(out, 0)
    return out, model, controller_file, entry


def test_shortened_paper_workflow_identifies_designs_and_holds_the_line(idle_workflow):
    out, model, _, entry = idle_workflow
    assert model.is_observer_stable()
    assert (out / "design" / "pole_zero.png").stat().st_size > 0
    assert (out / "identification" / "hankel_singular_values.png").stat().st_size > 0
    assert entry["samples"] > 150
    assert abs(entry["cross_track_mean_m"]) < 0.2 and entry["cross_track_std_m"] < 0.35
    assert entry["true_cross_track_std_m"] < 1.0
    assert entry["lockstep_timeouts"] == 0
    assert entry["warn_diagnostics_while_tracking"] == 0 and entry["safe_holds_while_tracking"] == 0


def test_the_closed_loop_is_the_same_beside_cpu_burners(env, idle_workflow, tmp_path):
    """The workflow's closed loop again, on its controller file, beside two CPU burners. Lockstep: the same samples,
    so the same scores exactly (the arithmetic is the same sequence of IEEE operations on the same inputs; only
    wall-clock figures may differ)."""
    _, _, controller_file, entry = idle_workflow
    with cpu_burners(2):
        busy_entry = workflow_closed_loop(Workflow(out=tmp_path, params_dir=PARAMS, domain_id=int(env["ROS_DOMAIN_ID"]),
                                                   log=lambda s: None), controller_file)
    for key in (*SCORE_KEYS, "samples", "true_samples", "sim_s", "lockstep_timeouts"):
        assert entry[key] == busy_entry[key], f"{key}: {entry[key]!r} idle, {busy_entry[key]!r} busy"


def test_graph_processes_are_gone_after_the_runs(env, tmp_path_factory):
    """Every node process that a graph of this test process started (each graph.log under its temporary folder names
    them) has ended: no other graph on the machine counts."""
    pids = started_node_pids(tmp_path_factory.getbasetemp())
    assert len(pids) >= 3 * len(NODES), f"the runs above logged their node starts: {pids}"
    assert still_running(pids, wait_s=10.0) == [], "node processes left running"
