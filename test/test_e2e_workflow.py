"""End to end across processes: plant_sim and can_bridge on a udp_multicast CAN bus, line_guidance,
lqg_controller or the identification pilot, and the recorder, over DDS (issues 4-6).

A shortened version of the demo: fails when a node dies, a bag cannot be
read, identification or design fails, or the cross-track figures miss
their targets.
"""

from __future__ import annotations

import math
import subprocess

import pytest
from conftest import PARAMS
from rosbags.rosbag2 import Reader

from atlantis_gnc.core.kinematic import discretize, normalized_kinematic_model
from atlantis_gnc.core.lqg import ControllerKind, design_controller, load_controller, save_controller
from atlantis_gnc.core.statespace import load_model
from atlantis_sim.closed_loop import SimRun, back_and_forth, run_sim, straight_line
from atlantis_sim.workflow import ORIGIN_DEG, Workflow, closed_loop, design, identification_runs, identify_model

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
        record_bag=tmp_path / "bag", settle_s=40.0, sim={"speed_factor": 5.0, "initial_north_m": 3.0, "plant.seed": 2},
        wall_timeout_s=150.0,
    ), params_dir=PARAMS, log_dir=tmp_path / "logs", domain_id=int(env["ROS_DOMAIN_ID"]))
    assert run.exit_codes == dict.fromkeys(NODES, 0)
    s = run.score
    assert s is not None and s.samples > 200 and s.true_samples > 400
    # The kinematic LQR (y_max 0.6 m) against the lagging plant through the multi-process loop: at 10x its STE
    # std measured 0.18-0.32 m and once 1.02 m (a limit cycle from the loop's latency), so this runs at 5x;
    # open loop drifts metres. With the 0.36 m GPS error TSE stays under 1 m.
    assert abs(s.cross_track_mean_m) < 0.15 and s.cross_track_std_m < 0.5
    assert abs(s.true_cross_track_mean_m) < 1.0 and s.true_cross_track_std_m < 1.0
    assert run.samples.command_modes.count(0) > 200  # MODE_CONTROL commands went through the bridge to the rudder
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
        sim={"speed_factor": 5.0, "initial_north_m": 2.0}, can_interface="virtual", can_channel="e2e",
        wall_timeout_s=90.0,
    ), params_dir=PARAMS, log_dir=tmp_path / "logs", domain_id=int(env["ROS_DOMAIN_ID"]))
    assert run.exit_codes == {"line_guidance": 0, "lqg_controller": 0, "sim_with_bridge": 0}
    assert run.score is not None and run.score.samples > 150 and run.score.cross_track_std_m < 0.3


def test_shortened_paper_workflow_from_bags_to_line_following(env, tmp_path):
    w = Workflow(out=tmp_path, params_dir=PARAMS, domain_id=int(env["ROS_DOMAIN_ID"]), log=lambda s: None)
    bags = identification_runs(w, [2.5], length_m=200.0, passes=3)
    model_file = identify_model(w, bags, order=4, observer_order=40)
    model = load_model(model_file, require_observer=True)
    assert model.n_states == 4 and model.is_observer_stable()
    assert [str(b.resolve()) for b in bags] == model.provenance["bags"]
    controller_file = design(w, model_file, cross_track_max_m=0.3)
    assert (tmp_path / "design" / "pole_zero.png").stat().st_size > 0
    assert (tmp_path / "identification" / "hankel_singular_values.png").stat().st_size > 0
    load_controller(controller_file)
    entry = closed_loop(w, "trolling", controller_file, back_and_forth(ORIGIN_DEG, length_m=200.0, passes=1),
                        duration_s=110.0, sim={"initial_north_m": 3.0, "plant.seed": 5}, settle_s=30.0)
    assert entry["samples"] > 150
    assert abs(entry["cross_track_mean_m"]) < 0.2 and entry["cross_track_std_m"] < 0.35
    assert entry["true_cross_track_std_m"] < 1.0


def test_graph_processes_are_gone_after_the_runs(env):
    out = subprocess.run(["pgrep", "-f", "lib/atlantis_(gnc|sim|can_bridge)/"], capture_output=True, text=True)
    assert out.stdout.strip() == "", f"node processes left running: {out.stdout}"
