"""End to end: plant_sim, line_guidance and lqg_controller as separate processes over DDS.

A shortened version of the demo's trolling-motor run; fails when the
cross-track figures miss their targets.
"""

from __future__ import annotations

import math
import subprocess

import pytest
from conftest import PARAMS

from atlantis_gnc.core.kinematic import discretize, normalized_kinematic_model
from atlantis_gnc.core.lqg import ControllerKind, design_controller, save_controller
from atlantis_sim.closed_loop import run_closed_loop, straight_line

pytestmark = pytest.mark.e2e


def test_closed_loop_across_processes_holds_the_line(e2e_env, tmp_path, monkeypatch):
    for key, value in e2e_env.items():
        monkeypatch.setenv(key, value)
    model = discretize(normalized_kinematic_model())
    design = design_controller(model, cross_track_max=0.6 / 4.0, rudder_rate_max_rad_s=math.radians(25),
                               kind=ControllerKind.KINEMATIC_LQR)
    controller = save_controller(tmp_path / "controller.yaml", design)
    line = straight_line((36.8, -121.8), length_m=600.0)
    run = run_closed_loop(
        params_dir=PARAMS, log_dir=tmp_path / "logs", controller_file=controller, lines=[line],
        duration_s=120.0, settle_s=40.0, sim_overrides={"speed_factor": 10.0, "initial_north_m": 3.0, "seed": 2},
        domain_id=int(e2e_env["ROS_DOMAIN_ID"]), wall_timeout_s=120.0,
    )
    assert run.exit_codes == {"lqg_controller": 0, "line_guidance": 0, "plant_sim": 0}
    s = run.score
    assert s.samples > 200 and s.true_samples > 400
    # Targets for the kinematic LQR with a 0.36 m GPS error: STE std well under 0.3 m, TSE under 1 m.
    assert abs(s.cross_track_mean_m) < 0.15 and s.cross_track_std_m < 0.3
    assert abs(s.true_cross_track_mean_m) < 1.0 and s.true_cross_track_std_m < 1.0
    assert run.samples.command_modes.count(0) > 200  # MODE_CONTROL commands reached the plant


def test_graph_processes_are_gone_after_the_run(e2e_env):
    out = subprocess.run(["pgrep", "-f", "lib/atlantis_(gnc|sim)/"], capture_output=True, text=True)
    assert out.stdout.strip() == "", f"node processes left running: {out.stdout}"
