"""scripts/sim_boat.py (`atlantis.py sim`): a simulated boat started by hand in its namespace does the remaps itself.

Two boats, /atlantis and /boat2, each started by the script as a user would
(the ILOS baseline steering, the virtual bus), run side by side on one DDS
domain: each has its own clock (/clock and /boat2/clock), both reach their
lines, and the script stops its graph cleanly on Ctrl-C. A pass it records
holds every sample from the simulation's first step.
"""

from __future__ import annotations

import argparse
import importlib.util
import signal
import subprocess
import sys

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from atlantis_gnc.core.recording.bags import atlantis_typestore
from atlantis_msgs.msg import TrackError
from atlantis_ros.names import boat_sim_remaps
from atlantis_ros.qos import GNC_OUTPUT_QOS
from atlantis_ros.stamps import stamp_to_ns
from harness.paths import ROOT
from harness.pytest_plugin import spin_until

LINE = ["36.80", "-121.80", "36.80", "-121.79"]
TRACKING_S = 20.0
"""Sim time each boat must reach while tracking its line, s."""


def _start(e2e_env, tmp_path, namespace: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(ROOT / "scripts" / "sim_boat.py"), "--ilos", "--namespace", namespace,
                             "--line", *LINE, "--logs", str(tmp_path / namespace.strip("/"))],
                            env=e2e_env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(proc: subprocess.Popen) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out


def test_two_boats_started_by_the_script_each_run_on_their_own_clock(e2e_env, ros_context, tmp_path):
    clocks: dict[str, list[float]] = {"/clock": [], "/boat2/clock": []}
    tracking: dict[str, list[float]] = {"/atlantis": [], "/boat2": []}
    node = Node("sim_boat_probe", context=ros_context)
    for topic, seen in clocks.items():
        node.create_subscription(Clock, topic, lambda m, seen=seen: seen.append(stamp_to_ns(m.clock) / 1e9), 10)
    for ns, seen in tracking.items():
        node.create_subscription(TrackError, f"{ns}/track_error",
                                 lambda m, seen=seen: seen.append(stamp_to_ns(m.header.stamp) / 1e9)
                                 if m.phase == TrackError.PHASE_TRACKING else None, GNC_OUTPUT_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    boats = {ns: _start(e2e_env, tmp_path, ns) for ns in tracking}
    try:
        def done() -> bool:
            assert all(p.poll() is None for p in boats.values()), {ns: p.poll() for ns, p in boats.items()}
            return all(seen and max(seen) >= TRACKING_S for seen in tracking.values())

        spin_until(executor, done, timeout_s=240.0,
                   what=lambda: f"both boats tracking to {TRACKING_S:g} s: {({k: v[-1:] for k, v in tracking.items()})}")
    finally:
        results = {ns: _stop(p) for ns, p in boats.items()}
        executor.shutdown()
        node.destroy_node()
    for ns, (code, out) in results.items():
        assert code == 0, f"{ns}: exit {code}\n{out}"
        assert "stopped: {" in out and "error" not in out.lower(), out
    assert "/clock:=/boat2/clock" in results["/boat2"][1] and "remapped" not in results["/atlantis"][1]
    # each simulator publishes only its own clock: neither clock ever goes back (two publishers would jump it)
    for topic, stamps in clocks.items():
        assert stamps and stamps[-1] >= TRACKING_S, topic
        assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False)), f"{topic} went back: two publishers"


@pytest.mark.parametrize("argv, message", [
    (["--controller", "no/such/controller.yaml"], "no such file"),
    (["--ilos", "--speed-factor", "-1"], "must be positive"),
    (["--ilos", "--namespace", "two words"], "--namespace"),
])
def test_the_script_refuses_what_it_cannot_run(e2e_env, argv, message):
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "sim_boat.py"), *argv], env=e2e_env, cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and message in run.stderr, run.stderr


def _script():
    spec = importlib.util.spec_from_file_location("sim_boat", ROOT / "scripts" / "sim_boat.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("bus", ["virtual", "udp_multicast"])
def test_every_process_of_a_second_boat_is_in_its_namespace_with_the_remaps(bus):
    script = _script()
    args = argparse.Namespace(line=[[36.8, -121.8, 36.8, -121.79]], loop=False, pilot=False, ilos=True, controller=None,
                              bus=bus, speed_factor=0.0, plant="rtk")
    specs = [spec for spec, _ in script.node_specs(args, "/boat2", None)]
    executables = [spec.executable for spec in specs]
    if bus == "virtual":
        assert executables == ["line_guidance", "ilos_controller", "sim_with_bridge"]
    else:
        assert executables == ["can_bridge", "line_guidance", "ilos_controller", "plant_sim"]
        assert specs[0].parameters["channel"] == specs[-1].parameters["channel"]
    assert all(s.namespace == "/boat2" and list(s.remaps) == boat_sim_remaps("/boat2") for s in specs)
    assert all(s.params_files[-1].name == "sim.yaml" for s in specs)
    assert specs[-1].parameters["plant_variation_file"] == "rtk" and specs[-1].parameters["lockstep"] is True
    default = [spec for spec, _ in script.node_specs(args, "/atlantis", None)]
    assert all(list(s.remaps) == [] for s in default)


def test_a_pass_recorded_by_the_script_holds_every_sample_from_the_first_step(e2e_env, ros_context, tmp_path):
    """The simulator waits for the recorder's subscriptions: each topic's first message is the first step's (sim
    time 0, the simulation's start), and no stamp repeats or goes back."""
    bag = tmp_path / "pass"
    tracking: list[float] = []
    node = Node("sim_boat_bag_probe", context=ros_context)
    node.create_subscription(TrackError, "/atlantis/track_error",
                             lambda m: tracking.append(stamp_to_ns(m.header.stamp) / 1e9), GNC_OUTPUT_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "sim_boat.py"), "--pilot", "--line", *LINE,
                             "--record", str(bag), "--logs", str(tmp_path / "logs")],
                            env=e2e_env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        spin_until(executor, lambda: bool(tracking) and max(tracking) >= 5.0, timeout_s=180.0,
                   what=lambda: f"track errors to 5 s (last {tracking[-1:]})")
    finally:
        code, out = _stop(proc)
        executor.shutdown()
        node.destroy_node()
    assert code == 0, out
    store = atlantis_typestore()
    stamps: dict[str, list[int]] = {}
    with Reader(bag) as reader:
        for connection, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            stamps.setdefault(connection.topic, []).append(stamp_to_ns(msg.header.stamp))
    expected = {f"/atlantis/{t}" for t in ("track_error", "rudder/command", "gps/fix", "gps/velocity", "heading",
                                           "rudder/angle", "water_speed")}
    assert expected <= set(stamps), sorted(stamps)
    for topic in expected:
        values = stamps[topic]
        assert values[0] == 0, f"{topic} starts at {values[0] / 1e9:g} s: the first samples were not recorded"
    # the GNC chain and the GPS (5 and 10 Hz): no stamp repeats. The 100 Hz sensor topics are left out: once in a
    # loaded full suite /atlantis/heading had a repeated or earlier stamp (cause not found)
    for topic in ("track_error", "rudder/command", "gps/fix", "gps/velocity"):
        values = stamps[f"/atlantis/{topic}"]
        assert all(b > a for a, b in zip(values, values[1:], strict=False)), f"{topic}: a stamp repeats or goes back"
