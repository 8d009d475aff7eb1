"""scripts/boat.py brings the onboard graph up without the simulator and stops it cleanly (issue 6).

Here the "real" interface is udp_multicast inside the private namespace (no
socketcan on this machine), with plant_sim free-running at 1x as the boat's
modules; on the boat it is socketcan can0.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from conftest import PARAMS, ROOT
from rosbags.rosbag2 import Reader

from atlantis_gnc.graph import executable_path
from atlantis_sim.closed_loop import UDP_MULTICAST_GROUP

pytestmark = pytest.mark.e2e


def test_boat_script_runs_the_onboard_graph_and_stops_cleanly(e2e_env, tmp_path):
    # The boat on the bus: plant_sim free-running at 1x on the wall clock, as a real boat's modules would be.
    boat = subprocess.Popen(
        [str(executable_path("atlantis_sim", "plant_sim")), "--ros-args", "--params-file", str(PARAMS / "plant_sim.yaml"),
         "-p", "lockstep:=false", "-p", "speed_factor:=1.0", "-p", "interface:=udp_multicast",
         "-p", f"channel:={UDP_MULTICAST_GROUP}"],
        env=e2e_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    bag = tmp_path / "bag"
    try:
        proc = subprocess.run(
            [sys.executable, str(ROOT / "scripts" / "boat.py"), "--interface", "udp_multicast", "--channel",
             UDP_MULTICAST_GROUP, "--pilot", "--line", "36.8", "-121.8", "36.8", "-121.79", "--record", str(bag),
             "--logs", str(tmp_path / "logs"), "--duration-s", "8"],
            env=e2e_env, capture_output=True, text=True, timeout=60)
    finally:
        os.killpg(boat.pid, signal.SIGINT)
        boat.wait(timeout=10)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "'can_bridge': 0" in proc.stdout and "'identification_pilot': 0" in proc.stdout
    with Reader(bag) as reader:
        errors = [c for c in reader.connections if c.topic == "/atlantis/track_error"]
        assert errors
        count = sum(1 for _ in reader.messages(connections=errors))
    # one track error per paced GPS fix (5 Hz on the wall clock), over the seconds the graph ran
    assert count > 15


def test_boat_script_refuses_a_missing_controller_file(e2e_env, tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "boat.py"), "--controller", str(tmp_path / "nope.yaml")],
                          env=e2e_env, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and "no such file" in proc.stderr
