"""A node renamed on the command line (`-r __node:=`) keeps the parameter file sections of its own name.

The recorder as a user starts it, with the installed parameter files keyed
``/**/recorder`` and the simulation overlay (``use_sim_time: true``), renamed
``rec2``: its parameter services (what ``ros2 param get`` calls) give the
files' values, and its log says which sections it took.
"""

from __future__ import annotations

import signal
import subprocess

import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from atlantis_ros.graph import executable_path
from harness.paths import ROOT
from harness.pytest_plugin import spin_until

PARAMS = ROOT / "params"
STOP_WAIT_S = 30.0


def _value(msg):
    from rcl_interfaces.msg import Parameter as ParameterMsg

    return Parameter.from_parameter_msg(ParameterMsg(name="x", value=msg)).value


def _parameters(ros_context, executor, node_name: str, names: list[str]) -> dict:
    client_node = Node("param_client", context=ros_context)
    executor.add_node(client_node)
    try:
        client = AsyncParameterClient(client_node, node_name)
        spin_until(executor, client.services_are_ready, 60.0, what=f"the parameter services of {node_name}")
        future = client.get_parameters(names)
        spin_until(executor, future.done, 30.0, what="the parameter values")
        return dict(zip(names, (_value(v) for v in future.result().values), strict=True))
    finally:
        executor.remove_node(client_node)
        client_node.destroy_node()


def _start(e2e_env, tmp_path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [str(executable_path("atlantis_gnc", "recorder")), "--ros-args", *extra,
         "--params-file", str(PARAMS / "recorder.yaml"), "--params-file", str(PARAMS / "sim.yaml"),
         "-p", f"output:={tmp_path / 'bag'}"],
        env=e2e_env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=STOP_WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def test_a_renamed_recorder_keeps_its_file_parameters_and_the_sim_clock(e2e_env, ros_context, executor, tmp_path):
    own = yaml.safe_load((PARAMS / "recorder.yaml").read_text())["/**/recorder"]["ros__parameters"]
    proc = _start(e2e_env, tmp_path, "-r", "__node:=rec2")
    try:
        values = _parameters(ros_context, executor, "/atlantis/rec2", ["use_sim_time", "topics", "queue_depth"])
    finally:
        out = _stop(proc)
    assert values["use_sim_time"] is True, out  # from sim.yaml's /**/recorder section
    assert values["topics"] == own["topics"] and values["queue_depth"] == own["queue_depth"]
    assert "renamed from /atlantis/recorder: taking the parameters of" in out and "sim.yaml: /**/recorder" in out


def test_a_section_for_the_new_name_is_all_the_renamed_node_takes(e2e_env, ros_context, executor, tmp_path):
    mine = tmp_path / "rec3.yaml"
    mine.write_text("/**/rec3:\n  ros__parameters:\n    queue_depth: 7\n")
    proc = _start(e2e_env, tmp_path, "-r", "__node:=rec3", "--params-file", str(mine))
    try:
        values = _parameters(ros_context, executor, "/atlantis/rec3", ["use_sim_time", "queue_depth"])
    finally:
        out = _stop(proc)
    assert values == {"use_sim_time": False, "queue_depth": 7}, out
    assert "renamed from" not in out
