"""The recorder on real rclpy and DDS: offered QoS and distro in the bag, clock gating, splits (in-process), and a
recorder process killed by SIGKILL mid-run whose bag rosbags and identification's reader then open."""

from __future__ import annotations

import math
import os
import signal
import time

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from ruamel.yaml import YAML
from std_msgs.msg import String

from atlantis_gnc.core.recording import PassOptions, atlantis_typestore, read_passes
from atlantis_gnc.nodes.recorder import RecorderNode
from atlantis_msgs.msg import RudderCommand, TrackError
from atlantis_ros.graph import NodeSpec, node_graph
from atlantis_ros.qos import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from atlantis_ros.stamps import ns_to_stamp
from harness.paths import PARAMS
from harness.pytest_plugin import spin_until

TRACK, COMMAND, LATCHED, SENSOR = "/atlantis/track_error", "/atlantis/rudder/command", "/test/latched", "/test/sensor"
WIRED = "/test/recorder_wired"
NS = 1_000_000_000


def metadata(bag):
    return YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def clock_msg(t_s: float) -> Clock:
    return Clock(clock=ns_to_stamp(round(t_s * NS)))


def test_the_bag_stores_offered_qos_and_distro_holds_messages_until_the_clock_and_splits(ros_context, executor,
                                                                                          sim_clock, tmp_path):
    bag = tmp_path / "bag"
    recorder = RecorderNode(context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("output", value=str(bag)),
        Parameter("topics", value=[TRACK, LATCHED, SENSOR]), Parameter("discovery_period_s", value=0.05),
        Parameter("max_bag_duration_s", value=1.0)])
    probe = Node("probe", context=ros_context)
    latched = probe.create_publisher(String, LATCHED, LATCHED_QOS)
    latched.publish(String(data="mission"))  # before the recorder subscribes: transient-local brings it
    track = probe.create_publisher(TrackError, TRACK, COMMAND_QOS)
    sensor = probe.create_publisher(String, SENSOR, SENSOR_QOS)
    executor.add_node(recorder)
    executor.add_node(probe)
    spin_until(executor, lambda: not recorder.pending and track.get_subscription_count() > 0
               and sensor.get_subscription_count() > 0 and sim_clock.publisher.get_subscription_count() > 0)
    for k in range(5):  # no /clock yet: the recorder's time is 0
        track.publish(TrackError(line_id=1, cross_track_m=float(k)))
    spin_until(executor, lambda: len(recorder.gate.held) == 6)  # 5 track errors and the latched mission
    assert recorder.counts[TRACK] == 0

    first_clock_s = 100.0
    for k in range(30):  # 3 s of sim time, a new file every second
        now_ns = round((first_clock_s + 0.1 * k) * NS)
        sim_clock.set(now_ns)
        spin_until(executor, lambda now_ns=now_ns: recorder.get_clock().now().nanoseconds >= now_ns)
        track.publish(TrackError(line_id=1, cross_track_m=float(5 + k)))
        sensor.publish(String(data=str(k)))
        spin_until(executor, lambda k=k: recorder.counts[TRACK] == 6 + k)
    spin_until(executor, lambda: recorder.counts[SENSOR] >= 20)  # best effort: most arrive
    recorder.destroy_node()
    probe.destroy_node()

    store = atlantis_typestore()
    meta = metadata(bag)
    assert meta["ros_distro"] == "jazzy" and meta["version"] == 9
    assert len(meta["relative_file_paths"]) >= 3 and meta["relative_file_paths"] == [f["path"] for f in meta["files"]]
    assert meta["custom_data"]["atlantis.held_before_clock"] == "6"
    with Reader(bag) as reader:
        assert reader.ros_distro == "jazzy"
        assert reader.start_time >= first_clock_s * NS  # never 1970
        by_topic = {c.topic: c for c in reader.connections}
        (offered_track,) = by_topic[TRACK].ext.offered_qos_profiles
        (offered_latched,) = by_topic[LATCHED].ext.offered_qos_profiles
        (offered_sensor,) = by_topic[SENSOR].ext.offered_qos_profiles
        assert (offered_track.reliability, offered_track.durability) == (QosReliability.RELIABLE, QosDurability.VOLATILE)
        assert (offered_latched.reliability, offered_latched.durability) == (
            QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)
        assert offered_sensor.reliability == QosReliability.BEST_EFFORT
        rows = [(ts, c.topic, raw) for c, ts, raw in reader.messages()]
    stamps = [ts for ts, _, _ in rows]
    assert min(stamps) >= first_clock_s * NS and stamps == sorted(stamps)
    track_values = [store.deserialize_cdr(raw, "atlantis_msgs/msg/TrackError").cross_track_m
                    for _, topic, raw in rows if topic == TRACK]
    assert track_values == [float(k) for k in range(35)]  # the held ones first, none lost
    assert [store.deserialize_cdr(raw, "std_msgs/msg/String").data for _, t, raw in rows if t == LATCHED] == ["mission"]


def identification_step(k: int, dt_s: float) -> tuple[TrackError, RudderCommand]:
    """Sample k of a synthetic identification pass: a weave within a metre of the line, the rudder slewing."""
    t_s = k * dt_s
    stamp = ns_to_stamp(round(t_s * NS))
    error = TrackError(line_id=1, valid=True, phase=0, cross_track_m=0.8 * math.sin(0.3 * t_s),
                       azimuth_error_rad=0.1 * math.cos(0.3 * t_s), rudder_angle_rad=0.2 * math.sin(0.7 * t_s),
                       speed_mps=2.0, line_length_m=1000.0)
    error.header.stamp = stamp
    command = RudderCommand(mode=RudderCommand.MODE_OPEN_LOOP, rudder_rate_rad_s=0.4 * math.copysign(1.0, math.sin(0.9 * t_s)))
    command.header.stamp = stamp
    return error, command


def test_a_recorder_killed_by_sigkill_mid_run_leaves_a_bag_identification_reads(e2e_env, ros_context, tmp_path):
    """The recorder process records a synthetic identification run on sim time (5x the wall clock), split every
    20 s of sim time, and is SIGKILLed 50 s in; its bag opens in rosbags as it was left, and read_passes cuts the
    pass from it, missing at most the last second (wall) before the kill."""
    bag = tmp_path / "bag"
    dt_s, speed_factor, kill_at_s = 0.2, 5.0, 50.0
    probe = Node("pass_source", context=ros_context)
    track = probe.create_publisher(TrackError, TRACK, COMMAND_QOS)
    command = probe.create_publisher(RudderCommand, COMMAND, COMMAND_QOS)
    clock = probe.create_publisher(Clock, "/clock", 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    published_wall: dict[int, float] = {}
    with node_graph(tmp_path / "logs", e2e_env) as graph:
        proc = graph.start(NodeSpec("atlantis_gnc", "recorder", [PARAMS / "recorder.yaml", PARAMS / "sim.yaml"], {
            "output": str(bag), "topics": [TRACK, COMMAND], "announce_wired": WIRED, "max_bag_duration_s": 20.0}))
        spin_until(executor, lambda: (graph.check_alive() or True) and probe.count_publishers(WIRED) > 0
                   and track.get_subscription_count() > 0 and command.get_subscription_count() > 0, timeout_s=120.0)
        clock.publish(clock_msg(dt_s))
        start = time.monotonic()
        k = 1
        while True:
            t_s = k * dt_s
            if t_s >= kill_at_s:
                os.killpg(proc.pid, signal.SIGKILL)
                killed_wall = time.monotonic()
                break
            error, rudder = identification_step(k, dt_s)
            clock.publish(clock_msg(t_s))
            track.publish(error)
            command.publish(rudder)
            published_wall[round(t_s * NS)] = time.monotonic()
            k += 1
            executor.spin_once(timeout_sec=max(0.0, start + t_s / speed_factor - time.monotonic()))
        assert proc.wait(timeout=60) == -signal.SIGKILL

    meta = metadata(bag)
    assert meta["ros_distro"] == "jazzy" and len(meta["relative_file_paths"]) >= 2  # split at 20 and 40 s
    store = atlantis_typestore()
    with Reader(bag) as reader:  # as the kill left it: no repair
        (connection,) = [c for c in reader.connections if c.topic == TRACK]
        stamps = [store.deserialize_cdr(raw, connection.msgtype).header for _, _, raw in reader.messages([connection])]
    recorded = [h.stamp.sec * NS + h.stamp.nanosec for h in stamps]
    last_ns = max(recorded)
    lost_wall_s = killed_wall - published_wall[last_ns]
    print(f"recorded {len(recorded)} of {len(published_wall)} track errors; lost the last {lost_wall_s:.2f} s (wall) "
          f"= {(max(published_wall) - last_ns) / NS:.1f} s of sim time")
    assert recorded == sorted(published_wall)[:len(recorded)]  # no gap: a prefix of what was published
    assert lost_wall_s <= 1.0

    (record,) = read_passes([bag], PassOptions(settle_s=5.0, min_pass_s=30.0))
    assert record.meta["line_id"] == 1
    end_s = record.meta["start_s"] + (record.n_samples - 1) * record.dt_s
    assert end_s >= last_ns / NS - 2 * dt_s
