"""scripts/boat.py brings the onboard graph up without the simulator and stops it cleanly (issue 6).

Here the "real" interface is udp_multicast inside the private namespace (no
socketcan on this machine); on the boat it is socketcan can0.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import ROOT
from rosbags.rosbag2 import Reader

from atlantis_sim.closed_loop import UDP_MULTICAST_GROUP

pytestmark = pytest.mark.e2e


def test_boat_script_runs_the_onboard_graph_and_stops_cleanly(e2e_env, tmp_path):
    bag = tmp_path / "bag"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "boat.py"), "--interface", "udp_multicast", "--channel",
         UDP_MULTICAST_GROUP, "--pilot", "--line", "36.8", "-121.8", "36.8", "-121.79", "--record", str(bag),
         "--logs", str(tmp_path / "logs"), "--duration-s", "6"],
        env=e2e_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "'can_bridge': 0" in proc.stdout and "'identification_pilot': 0" in proc.stdout
    with Reader(bag) as reader:
        assert "/atlantis/track_error" in {c.topic for c in reader.connections}
        assert reader.message_count > 10  # invalid track errors at 5 Hz: no GPS on this bus


def test_boat_script_refuses_a_missing_controller_file(e2e_env, tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "boat.py"), "--controller", str(tmp_path / "nope.yaml")],
                          env=e2e_env, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and "no such file" in proc.stderr
