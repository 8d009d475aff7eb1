"""Live parameters: every parameter of every node is read-only with its reason or applied when set.

Through the real parameter services (rclpy's AsyncParameterClient, what
`ros2 param` uses) on real nodes in-process: each node's parameters are
enumerated and each is either refused (read-only, the reason in its
description) or accepted and in force; the ones a user tunes on the water
change the next step's output; a value refused at start is refused at run
time with the same reason. Start-up errors of the installed executables are
one `error:` line and exit 2, never a traceback.
"""

from __future__ import annotations

import array
import math
import subprocess
from typing import Any

import pytest
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from test_can_bridge_node import Bridge
from test_controller_node import Harness
from test_guidance_node import END, MS, ORIGIN, STEADY, T0, Graph, moving_east

from atlantis_can_bridge.nodes.can_bridge import CanBridgeNode
from atlantis_gnc.core.control import IlosInput, IlosLoop, ilos_parameters_from_settings
from atlantis_gnc.nodes import lqg_controller
from atlantis_gnc.nodes.foxglove_bridge import FoxgloveBridgeNode
from atlantis_gnc.nodes.identification_pilot import IdentificationPilotNode
from atlantis_gnc.nodes.ilos_controller import IlosControllerNode
from atlantis_gnc.nodes.line_guidance import LineGuidanceNode
from atlantis_gnc.nodes.recorder import RecorderNode
from atlantis_gnc.nodes.standard_views import StandardViewsNode
from atlantis_msgs.msg import ControllerState, RudderCommand, TrackError
from atlantis_ros.graph import executable_path
from atlantis_ros.params import READ_ONLY, ParameterError
from atlantis_ros.qos import COMMAND_QOS
from atlantis_ros.stamps import ns_to_stamp, stamp_to_ns
from atlantis_sim.nodes.plant_sim import PlantSimNode
from harness.closed_loop import kinematic_controller
from harness.paths import ROOT
from harness.pytest_plugin import spin_until

RCLPY_OWN = {"use_sim_time", "start_type_description_service"}
"""Parameters rclpy declares on every node (not ours)."""


@pytest.fixture(scope="module")
def controller_file(tmp_path_factory):
    return kinematic_controller(tmp_path_factory.mktemp("kinematic") / "controller.yaml")


class Params:
    """`ros2 param` for one node: describe, get and set through its parameter services, spinning `executor`."""

    def __init__(self, context, executor, node_name: str) -> None:
        self.client_node = Node("param_client", context=context)
        executor.add_node(self.client_node)
        self.executor = executor
        self.client = AsyncParameterClient(self.client_node, node_name)
        self.wait(self.client.services_are_ready)

    def wait(self, condition, timeout_s=20.0):
        spin_until(self.executor, condition, timeout_s, what="the parameter services", spin_s=0.02)

    def call(self, future):
        self.wait(future.done)
        return future.result()

    def names(self) -> list[str]:
        return sorted(self.call(self.client.list_parameters()).result.names)

    def describe(self, names):
        return {d.name: d for d in self.call(self.client.describe_parameters(names)).descriptors}

    def get(self, name: str) -> Any:
        return Parameter.from_parameter_msg(_msg(name, self.call(self.client.get_parameters([name])).values[0])).value

    def set(self, name: str, value: Any):
        """The SetParametersResult of setting `name` to `value` (an empty array as a list: rclpy cannot type it)."""
        value = list(value) if isinstance(value, array.array) and not value else value
        return self.call(self.client.set_parameters([Parameter(name, value=value)])).results[0]

    def close(self):
        self.client_node.destroy_node()


def _msg(name, value):
    from rcl_interfaces.msg import Parameter as ParameterMsg

    return ParameterMsg(name=name, value=value)


def _nearby(name: str, value: Any, descriptor) -> Any:
    """A valid value other than `value` (within the descriptor's range), for a generic live-set check."""
    alternatives = {"normalization": "paper", "on_fix_lost": "heading_hold"}
    if name in alternatives:
        return alternatives[name]
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        r = descriptor.integer_range[0] if descriptor.integer_range else None
        return value + 1 if r is None or value + 1 <= r.to_value else value - 1
    if isinstance(value, float):
        r = descriptor.floating_point_range[0] if descriptor.floating_point_range else None
        if r is None:
            return value * 1.1 + 0.1
        step = 0.01 * (r.to_value - r.from_value)
        return value + step if value + step <= r.to_value else value - step
    return value


def _nodes(context, tmp_path, controller_file, cli_args=(), bag="bag"):
    """Each node as a user starts it (files and buses it needs given), by name; `cli_args` as after `ros2 run`."""
    options = {"context": context, "cli_args": list(cli_args)}
    return {
        "line_guidance": lambda: LineGuidanceNode(**options),
        "lqg_controller": lambda: lqg_controller.LqgControllerNode(
            **options, parameter_overrides=[Parameter("controller_file", value=str(controller_file))]),
        "ilos_controller": lambda: IlosControllerNode(**options),
        "can_bridge": lambda: CanBridgeNode(**options, parameter_overrides=[
            Parameter("interface", value="virtual"), Parameter("channel", value="live_params_bridge")]),
        "plant_sim": lambda: PlantSimNode(**options, parameter_overrides=[
            Parameter("interface", value="virtual"), Parameter("channel", value="live_params_sim")]),
        "identification_pilot": lambda: IdentificationPilotNode(**options),
        "recorder": lambda: RecorderNode(**options, parameter_overrides=[
            Parameter("output", value=str(tmp_path / bag))]),
        "standard_views": lambda: StandardViewsNode(**options),
        "foxglove_bridge": lambda: FoxgloveBridgeNode(**options, parameter_overrides=[Parameter("port", value=0)]),
    }


NODE_NAMES = ["line_guidance", "lqg_controller", "ilos_controller", "can_bridge", "plant_sim", "identification_pilot",
              "recorder", "standard_views", "foxglove_bridge"]


@pytest.mark.parametrize("name", NODE_NAMES)
def test_every_parameter_is_read_only_with_its_reason_or_live(ros_context, tmp_path, controller_file, name):
    node = _nodes(ros_context, tmp_path, controller_file)[name]()
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    params = Params(ros_context, executor, node.get_fully_qualified_name())
    try:
        names = [n for n in params.names() if n not in RCLPY_OWN]
        assert names, f"{name} declares no parameters"
        descriptors = params.describe(names)
        live, read_only = [], []
        for pname in names:
            d = descriptors[pname]
            before = params.get(pname)
            if d.read_only:
                reason = d.description.split(READ_ONLY, 1)[1].strip(" )") if READ_ONLY in d.description else ""
                assert len(reason) > 10, f"{name}.{pname} is read-only without a reason: {d.description!r}"
                result = params.set(pname, before)
                assert not result.successful and "read-only" in result.reason, (pname, result.reason)
                read_only.append(pname)
            else:
                value = _nearby(pname, before, d)
                result = params.set(pname, value)
                assert result.successful, f"{name}.{pname} = {value!r} refused: {result.reason}"
                assert params.get(pname) == value
                values = getattr(node, "p", None)
                if values is not None and pname in values:
                    assert values[pname] == value, f"{name}.{pname}: the node's values did not take the set"
                live.append(pname)
        assert len(live) + len(read_only) == len(names)
    finally:
        params.close()
        executor.shutdown()
        node.destroy_node()


def _dumped_value(value):
    """A parameter value as `ros2 param dump` writes it (ros2param.api.get_value): arrays as lists, NOT_SET as null."""
    from rclpy.parameter import parameter_value_to_python

    python = parameter_value_to_python(value)
    return list(python) if hasattr(python, "__len__") and not isinstance(python, str) else python


def _nested(flat: dict) -> dict:
    """Dotted names as `ros2 param dump` nests them (`faults.gps_jump_m` -> faults: {gps_jump_m: ...})."""
    tree: dict = {}
    for name, value in flat.items():
        *groups, leaf = name.split(".")
        node = tree
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = value
    return tree


@pytest.mark.parametrize("name", NODE_NAMES)
def test_every_node_starts_from_its_own_parameter_dump(ros_context, tmp_path, controller_file, name):
    """`ros2 param dump` of a running node, fed back with --params-file, starts the node with the same values."""
    node = _nodes(ros_context, tmp_path, controller_file)[name]()
    fqn = node.get_fully_qualified_name()
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    params = Params(ros_context, executor, fqn)
    try:
        names = params.names()
        values = params.call(params.client.get_parameters(names)).values
        dumped = {n: _dumped_value(v) for n, v in zip(names, values, strict=True)}
    finally:
        params.close()
        executor.shutdown()
        node.destroy_node()
    assert all(v is not None for v in dumped.values()), [n for n, v in dumped.items() if v is None]
    dump = tmp_path / "dump.yaml"
    dump.write_text(yaml.safe_dump({fqn: {"ros__parameters": _nested(dumped)}}))
    again = _nodes(ros_context, tmp_path, controller_file, ["--ros-args", "--params-file", str(dump)], bag="bag2")[name]()
    try:
        restarted = {n: _dumped_value(again.get_parameter(n).get_parameter_value()) for n in names}
    finally:
        again.destroy_node()
    if name == "recorder":
        restarted["output"] = dumped["output"]  # a bag directory must not exist: the second run writes another
    assert restarted == dumped


# --- line_guidance: normalization, speed floor, outlier gate -------------------


def _guidance(ros_context):
    g = Graph(ros_context, lines=[ORIGIN[0], ORIGIN[1], END[0], END[1]])
    return g, Params(ros_context, g.executor, "/atlantis/line_guidance")


def test_guidance_normalization_and_speed_floor_change_from_the_next_step(ros_context):
    g, params = _guidance(ros_context)
    try:
        g.run(1000)
        last = g.errors[-1]
        assert last.normalization == TrackError.NORMALIZATION_EXACT and last.normalization_speed_mps == pytest.approx(2.0)
        assert params.set("normalization", "none").successful
        assert params.set("speed_floor_mps", 5.0).successful
        n = len(g.errors)
        g.run(1400, t_start_ms=1100)
        after = g.errors[n:]
        assert after and all(e.normalization == TrackError.NORMALIZATION_NONE for e in after)
        assert all(e.normalization_speed_mps == pytest.approx(5.0) for e in after)
        assert after[-1].cross_track_normalized == pytest.approx(after[-1].cross_track_m)
    finally:
        params.close()
        g.close()


def test_guidance_outlier_gate_thresholds_are_live(ros_context):
    g, params = _guidance(ros_context)

    def by_stamp():
        return {(stamp_to_ns(e.header.stamp) - T0) // MS: e for e in g.errors}

    try:
        g.run(2400, fix=lambda t: moving_east(t, north_m=51.5) if t == 1400 else moving_east(t), **STEADY)
        g.spin_until(lambda: 2400 in by_stamp())
        assert by_stamp()[1400].position_source == TrackError.SOURCE_DEAD_RECKONING  # 50 m in 0.2 s: an outlier
        assert by_stamp()[2400].outliers_rejected == 1
        assert params.set("outlier_sigma_factor", 100.0).successful
        assert params.set("max_speed_mps", 50.0).successful
        g.run(3600, t_start_ms=2500, fix=lambda t: moving_east(t, north_m=51.5) if t == 3000 else moving_east(t), **STEADY)
        g.spin_until(lambda: 3600 in by_stamp())
        jumped = by_stamp()[3000]
        assert jumped.position_source == TrackError.SOURCE_GPS and jumped.cross_track_m == pytest.approx(51.5, abs=0.05)
        assert by_stamp()[3600].outliers_rejected == 1  # none refused with the wider gate
    finally:
        params.close()
        g.close()


def test_a_value_refused_at_start_is_refused_at_run_time_with_the_same_reason(ros_context):
    with pytest.raises(ValueError) as at_start:
        LineGuidanceNode(context=ros_context, parameter_overrides=[Parameter("normalization", value="bogus")])
    with pytest.raises(ParameterError) as out_of_range:
        LineGuidanceNode(context=ros_context, parameter_overrides=[Parameter("speed_floor_mps", value=50.0)])
    assert str(out_of_range.value) == "parameter speed_floor_mps = 50.0 is out of range [0.1, 10.0]"
    g, params = _guidance(ros_context)
    try:
        result = params.set("normalization", "bogus")
        assert not result.successful and result.reason == str(at_start.value)
        result = params.set("speed_floor_mps", 50.0)
        # rclpy checks the descriptor's range before the node does, in its own words: the same parameter, value, bounds
        assert not result.successful and all(s in result.reason for s in ("speed_floor_mps", "50.0", "0.1", "10.0"))
        result = params.set("speed_floor_mps", math.nan)
        assert not result.successful
        assert params.get("normalization") == "exact" and g.node.guidance.settings.normalization.speed_floor_mps == 1.0
    finally:
        params.close()
        g.close()


# --- lqg_controller: cross-track limit, turn angle, failsafe stages ------------


def test_controller_limit_turn_angle_and_failsafe_stages_change_from_the_next_track_error(ros_context, controller_file):
    h = Harness(ros_context, controller_file, stale_after_s=10.0)
    params = Params(ros_context, h.executor, "/atlantis/lqg_controller")
    try:  # each track error stamped now (the node's clock): a stamp from the future would be held
        far = dict(cross_track_m=4.0, cross_track_normalized=4.0 / 6.25, normalization_speed_mps=2.5, speed_mps=2.5)
        _, state = h.send(None, **far)
        assert state.measurement[0] == pytest.approx(4.0 / 6.25)  # within the 5 m limit
        assert params.set("cross_track_limit_m", 1.0).successful
        _, state = h.send(None, **far)
        assert state.measurement[0] == pytest.approx(4.0 / 6.25)  # the governor (the default) clips nothing
        assert params.set("governor_enabled", False).successful and h.node.loop.governor is None
        _, state = h.send(None, **far)
        assert state.measurement[0] == pytest.approx(1.0 / 6.25)  # the clip: to 1 m

        turn = dict(far, phase=TrackError.PHASE_TURNING, turn_direction=1.0, rudder_angle_rad=0.0)
        cmd, _ = h.send(None, **turn)
        assert cmd.mode == RudderCommand.MODE_OPEN_LOOP and cmd.rudder_rate_rad_s > 0.0
        assert params.set("turn_rudder_angle_deg", 0.0).successful
        cmd, _ = h.send(None, **turn)
        assert cmd.mode == RudderCommand.MODE_OPEN_LOOP and cmd.rudder_rate_rad_s == pytest.approx(0.0, abs=1e-9)

        dr = dict(far, cross_track_m=0.1, cross_track_normalized=0.016, position_source=TrackError.SOURCE_DEAD_RECKONING)
        for _ in range(3):
            h.send(None, **dict(dr, position_source=TrackError.SOURCE_GPS))
        _, state = h.send(None, fix_lost_s=3.0, **dr)
        assert state.failsafe == ControllerState.FAILSAFE_HEADING_HOLD  # past dead_reckoning_max_s 2 s
        assert params.set("dead_reckoning_max_s", 10.0).successful
        _, state = h.send(None, fix_lost_s=3.2, **dr)
        assert state.failsafe == ControllerState.FAILSAFE_DEAD_RECKONING
        result = params.set("heading_hold_max_s", 5.0)  # under dead_reckoning_max_s: the start-up cross-check refuses it
        assert not result.successful and "heading_hold_max_s" in result.reason
        with pytest.raises(ValueError) as at_start:
            lqg_controller.LqgControllerNode(context=ros_context, parameter_overrides=[
                Parameter("controller_file", value=str(controller_file)), Parameter("dead_reckoning_max_s", value=10.0),
                Parameter("heading_hold_max_s", value=5.0)])
        assert result.reason == str(at_start.value)
    finally:
        params.close()
        h.close()


# --- ilos_controller: the gains ------------------------------------------------


def test_ilos_gains_change_from_the_next_track_error_as_the_core_computes(ros_context):
    node = IlosControllerNode(context=ros_context)
    probe = Node("probe", context=ros_context)
    commands: list[RudderCommand] = []
    probe.create_subscription(RudderCommand, "/atlantis/rudder/command", commands.append, COMMAND_QOS)
    pub = probe.create_publisher(TrackError, "/atlantis/track_error", COMMAND_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    params = Params(ros_context, executor, "/atlantis/ilos_controller")
    try:
        params.wait(lambda: pub.get_subscription_count() > 0 and node.command_pub.get_subscription_count() > 0)
        values = dict(node.p)
        reference = IlosLoop(ilos_parameters_from_settings(values),
                             turn_rudder_angle_rad=math.radians(values["turn_rudder_angle_deg"]),
                             cross_track_limit_m=values["cross_track_limit_m"])

        def send(k):
            msg = TrackError(valid=True, phase=TrackError.PHASE_TRACKING, line_id=1, cross_track_m=2.0 - 0.1 * k,
                             azimuth_error_rad=0.05, speed_mps=2.5)
            msg.header.stamp = ns_to_stamp(T0 + k * 200 * MS)
            n = len(commands)
            pub.publish(msg)
            params.wait(lambda: len(commands) > n)
            expected = reference.step(IlosInput(stamp_ns=T0 + k * 200 * MS, valid=True, phase=int(msg.phase), line_id=1,
                                                cross_track_m=msg.cross_track_m, azimuth_error_rad=msg.azimuth_error_rad,
                                                rudder_angle_rad=0.0, speed_mps=2.5, turn_direction=0))
            return commands[-1].rudder_rate_rad_s, expected.rudder_rate_rad_s

        for k in range(3):
            got, expected = send(k)
            assert got == pytest.approx(expected, abs=1e-12)
        new = {"integral_gain": 1.5, "lookahead_s": 6.0, "heading_bandwidth_rad_s": 0.5}
        for key, value in new.items():
            assert params.set(key, value).successful
        values.update(new)
        unchanged = IlosLoop(reference.controller.params)  # what the old gains would command
        reference.controller.params = ilos_parameters_from_settings(values)
        got, expected = send(3)
        assert got == pytest.approx(expected, abs=1e-12)
        assert unchanged.controller.params != reference.controller.params
    finally:
        params.close()
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()


# --- can_bridge: GPS covariance and centring -----------------------------------


def test_bridge_gps_std_and_centring_change_from_the_next_frame(ros_context):
    b = Bridge(ros_context, use_sim_time=True)
    params = Params(ros_context, b.executor, "/atlantis/can_bridge")
    position = {"latitude_deg": 36.8, "longitude_deg": -121.8}
    velocity = {"velocity_east_mps": 2.0, "velocity_north_mps": 0.0, "satellites": 9, "counter": 0, "fix_status": 2}
    try:
        def fix(t_ms):
            n = len(b.fixes)
            b.bus_time(t_ms)
            b.send("GPS_Position", **position)
            b.send("GPS_Velocity", **velocity)
            b.bus_time(t_ms + 100)
            b.spin_until(lambda: len(b.fixes) > n)
            return b.fixes[-1]

        assert fix(10_000).position_covariance[0] == pytest.approx(0.36 ** 2)
        assert params.set("gps_position_std_m", 2.0).successful
        assert fix(10_200).position_covariance[0] == pytest.approx(4.0)

        def centring_rate(t_ms):
            b.step(t_ms, -0.05)
            b.drain()
            safe = b.node.gate.commanded_safe
            b.command(9.9, mode=RudderCommand.MODE_SAFE, stamp_ns=t_ms * 1_000_000)
            b.spin_until(lambda: b.node.gate.commanded_safe == safe + 1)
            frames = [CODEC_DECODE(f) for f in b.drain() if f[0] == RUDDER_FRAME_ID]
            return frames[-1]["rudder_rate_rad_s"]

        assert centring_rate(40_000) == pytest.approx(0.05, abs=1e-4)  # -angle / 1 s
        assert params.set("centre_time_constant_s", 0.5).successful
        assert centring_rate(40_200) == pytest.approx(0.1, abs=1e-4)  # -angle / 0.5 s
        result = params.set("centre_time_constant_s", 0.1)  # under the command cycle: refused as at start
        assert not result.successful and "0.1" in result.reason
    finally:
        params.close()
        b.close()


def CODEC_DECODE(frame):
    from test_can_bridge_node import CODEC

    return CODEC.decode(frame[0], frame[1]).signals


def _rudder_frame_id():
    from test_can_bridge_node import RUDDER_ID

    return RUDDER_ID


RUDDER_FRAME_ID = _rudder_frame_id()


# --- start-up errors of the installed executables ------------------------------


BAD_STARTS = [
    ("atlantis_gnc", "line_guidance", ["-p", "speed_floor_mps:=50.0"],
     "line_guidance: error: parameter speed_floor_mps = 50.0 is out of range [0.1, 10.0]"),
    ("atlantis_gnc", "line_guidance", ["-p", "normalization:=bogus"],
     "line_guidance: error: parameter normalization must be exact, paper or none; found 'bogus'"),
    ("atlantis_gnc", "line_guidance", ["-p", "normalization:=3"],
     "line_guidance: error: parameter normalization = 3 is of type integer; expected string"),
    ("atlantis_gnc", "lqg_controller", ["-p", "cross_track_limit_m:=0.1"],
     "lqg_controller: error: parameter cross_track_limit_m = 0.1 is out of range [0.5, 100.0]"),
    ("atlantis_gnc", "ilos_controller", ["-p", "integral_gain:=-1.0"],
     "ilos_controller: error: parameter integral_gain = -1.0 is out of range [0.0, 10.0]"),
    ("atlantis_can_bridge", "can_bridge", ["-p", "bitrate:=5"],
     "can_bridge: error: parameter bitrate = 5 is out of range [10000, 1000000]"),
    ("atlantis_sim", "plant_sim", ["-p", "clock_period_s:=abc"],
     "plant_sim: error: parameter clock_period_s = 'abc' is of type string; expected double"),
]


@pytest.mark.parametrize(("package", "executable", "args", "line"), BAD_STARTS,
                         ids=[f"{b[1]}-{b[2][1].split(':=')[0]}" for b in BAD_STARTS])
def test_a_bad_value_at_start_is_one_error_line_and_exit_2(e2e_env, package, executable, args, line):
    proc = subprocess.run([str(executable_path(package, executable)), "--ros-args", *args], env=e2e_env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    err = [x for x in proc.stderr.splitlines() if x.strip()]
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert [x for x in err if "error:" in x] == [line], proc.stderr
