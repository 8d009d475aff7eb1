"""Two simulators on one /clock are refused, with the fix in the message.

A second simulated boat started with `-r __ns:=/boat2` alone still publishes
the global /clock: both boats' nodes would then see time jump between the two
simulators. Each simulator looks for another publisher of its clock topic and
exits 2 with one error line naming it and the remaps a second boat needs
(test_two_boats flies two boats given them, side by side).
"""

from __future__ import annotations

import signal
import subprocess
import time

from atlantis_ros.graph import executable_path
from atlantis_ros.names import boat_sim_remaps
from harness.paths import PARAMS, ROOT

EXIT_WAIT_S = 120.0
"""Bound on the wait for a refusing simulator to exit, s (wall; it checks every second once discovery has run)."""


def _sim(e2e_env, channel: str, *ros_args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [str(executable_path("atlantis_sim", "plant_sim")), "--ros-args", "--params-file", str(PARAMS / "plant_sim.yaml"),
         "-p", "interface:=virtual", "-p", f"channel:={channel}", *ros_args],
        env=e2e_env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _stop(proc: subprocess.Popen) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return proc.returncode, err


def _first_exit(procs: list[subprocess.Popen], bound_s: float) -> None:
    deadline = time.monotonic() + bound_s
    while all(p.poll() is None for p in procs):
        assert time.monotonic() < deadline, f"no simulator exited within {bound_s:g} s of sharing /clock"
        time.sleep(0.1)


def test_a_second_simulator_on_the_same_clock_exits_2_naming_it_and_the_remaps(e2e_env):
    first = _sim(e2e_env, "one_clock_a")
    second = _sim(e2e_env, "one_clock_b", "-r", "__ns:=/boat2")
    try:
        _first_exit([first, second], EXIT_WAIT_S)
    finally:
        results = [_stop(first), _stop(second)]
    refused = [(code, err) for code, err in results if "also publishes /clock" in err]
    assert refused, results
    for code, err in refused:
        (line,) = [x for x in err.splitlines() if "error:" in x]
        assert code == 2 and "Traceback" not in err, err
        assert "/atlantis/plant_sim also publishes /clock" in line or "/boat2/plant_sim also publishes /clock" in line
        assert all(f"-r {remap}" in line for remap in boat_sim_remaps("boat2")), line

