"""recorder: writes chosen topics to a rosbag2 bag, as `ros2 bag record` would, and survives being killed.

Parameters name the bag directory, the storage (mcap or sqlite3) and the
topics. Each topic is subscribed to as serialized data (no decoding) once it
has a publisher; the connection stores the type's full message definition
(ours from atlantis_msgs, the rest from ROS 2 Jazzy) and the QoS its
publishers offer (as the graph reports them), and the subscription adapts to
them (reliable / transient-local only if every publisher is), so a replay
offers the same QoS. The bag says `ros_distro: jazzy`.

Time: messages are logged at their receive time on the node's clock (sim
time under use_sim_time). Messages that arrive before the clock is valid (no
/clock yet: time 0) are held and logged at the first valid time, so no bag
begins in 1970 with a gap before its first real sample.

Crash safety (core/recording/bag_writer.py): the bag is flushed every
`flush_period_s` (wall), metadata.yaml with it: a recorder killed by SIGKILL
or a power loss leaves a bag that rosbags and `identify` open, losing at
most the last flush period. The bag is split by size or duration as asked.
"""

from __future__ import annotations

import importlib
import struct
import time
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Connection
from std_msgs.msg import Empty

from atlantis_gnc.core.recording import (
    STORAGES,
    BagWriteError,
    BagWriter,
    ClockGate,
    SplitPolicy,
    atlantis_typestore,
    qos_record,
    subscription_policy,
)
from atlantis_ros.names import in_boat_namespace
from atlantis_ros.params import ParameterSpec, declare_parameters, with_read_only_reason
from atlantis_ros.spin import run_node

__all__ = ["RecorderNode", "main", "PARAMETERS", "IDENTIFICATION_TOPICS", "header_stamp_ns"]

IDENTIFICATION_TOPICS = [
    "track_error", "rudder/command", "gps/fix", "gps/velocity",
    "heading", "rudder/angle", "water_speed",
]
"""What an identification pass needs, and the raw sensors behind it."""

NODE_NAME = "recorder"  # renamed by -r __node:=, it still takes its parameter file sections

PARAMETERS = with_read_only_reason((
    ParameterSpec("output", "", "bag directory to create (must not exist)", read_only=True),
    ParameterSpec("storage", "mcap", "rosbag2 storage: mcap or sqlite3 (both readable after a crash)", read_only=True),
    ParameterSpec("topics", IDENTIFICATION_TOPICS, "topics to record; a relative name is in the recorder's namespace "
                  "(the boat's)", read_only=True),
    ParameterSpec("discovery_period_s", 0.5, "how often to look for the types of topics not yet seen, s (wall)", 0.05, 10.0, read_only=True),
    ParameterSpec("queue_depth", 1000, "subscription queue depth", 1, 100000, read_only=True),
    ParameterSpec("announce_wired", "", "once every recorded topic's subscription has matched a publisher, create a "
                  "publisher on this topic (std_msgs/Empty), so that a simulator can wait for it; empty: no", read_only=True),
    ParameterSpec("record_from_s", 0.0, "messages whose header stamp is earlier are not written (counted), s; "
                  "e.g. the start-up of a simulation, so that every run's bag begins at the same sample", 0.0, 1e10, read_only=True),
    ParameterSpec("flush_period_s", 0.25, "the bag (and its metadata.yaml) is put on the disk, readable, this often, "
                  "s (wall): a killed recorder loses at most this much", 0.01, 10.0, read_only=True),
    ParameterSpec("max_bag_size_mb", 0.0, "start a new storage file in the bag once the current one holds this "
                  "much, MB (10^6 bytes); 0: never", 0.0, 1e7, read_only=True),
    ParameterSpec("max_bag_duration_s", 0.0, "start a new storage file in the bag once the current one spans this "
                  "long, s (log time); 0: never", 0.0, 1e9, read_only=True),
    ParameterSpec("max_held_messages", 100000, "messages held while the clock is not valid (use_sim_time, no /clock "
                  "yet), logged at the first valid time; beyond it the oldest are dropped (counted)", 0, 10000000,
                  read_only=True),
), "the bag and its subscriptions are set up at start")


class RecorderNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__(NODE_NAME, **in_boat_namespace(node_options))
        p = declare_parameters(self, PARAMETERS, default_name=NODE_NAME)
        if not p["output"]:
            raise ValueError("parameter output (the bag directory) is required")
        if p["storage"] not in STORAGES:
            raise ValueError(f"parameter storage must be one of {sorted(STORAGES)}; found {p['storage']!r}")
        self.typestore = atlantis_typestore()
        self.path = Path(p["output"])
        self.writer = BagWriter(self.path, storage=p["storage"], split=SplitPolicy.from_units(
            max_bag_size_mb=p["max_bag_size_mb"], max_bag_duration_s=p["max_bag_duration_s"]))
        try:
            self.writer.open()
        except BagWriteError as exc:
            raise ValueError(f"cannot create the bag {self.path}: {exc}") from exc
        self.pending = {self._resolved(topic) for topic in p["topics"]}
        self.counts: dict[str, int] = {}
        self.depth = p["queue_depth"]
        self.closed = False
        self.record_from_ns = round(p["record_from_s"] * 1e9)
        self.skipped = 0
        self.gate: ClockGate[tuple[Connection, str, bytes]] = ClockGate(p["max_held_messages"])
        self.flush_period_s = p["flush_period_s"]
        self.last_flush = time.monotonic()
        self.p = p
        self.announced: Any = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["discovery_period_s"], self.discover, clock=steady)
        self.create_timer(0.01, self.announce_when_wired, clock=steady)
        self.create_timer(self.flush_period_s, self.flush, clock=steady)
        self.get_logger().info(f"recording {sorted(self.pending)} to {self.path} ({p['storage']})")
        self.discover()

    def announce_when_wired(self) -> None:
        """Create the `announce_wired` publisher once all the recorded topics' subscriptions are matched."""
        if self.announced is not None or self.pending or not self.p["announce_wired"]:
            return
        if all(sub.get_publisher_count() > 0 for sub in self.subscriptions if sub.topic_name in self.counts):
            self.announced = self.create_publisher(Empty, self.p["announce_wired"], 1)
            self.get_logger().info(f"every recorded topic matched; announced on {self.p['announce_wired']}")

    def discover(self) -> None:
        """Subscribe to each pending topic that has a type and a publisher, storing the publishers' QoS."""
        self.announce_when_wired()
        if not self.pending or self.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic not in self.pending or not types:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # known from a subscriber only: its publishers' QoS is not known yet
            msgtype = types[0]
            offered = [_qos(info.qos_profile) for info in publishers]
            try:
                package, _, name = msgtype.split("/")
                msg_class = getattr(importlib.import_module(f"{package}.msg"), name)
                connection = self.writer.add_connection(topic, msgtype, typestore=self.typestore,
                                                        offered_qos_profiles=offered)
            except (BagWriteError, KeyError, ImportError, AttributeError, ValueError) as exc:
                self.get_logger().error(f"cannot record {topic} ({msgtype}): {exc}")
                self.pending.discard(topic)
                continue
            policy = subscription_policy(offered)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                reliability=ReliabilityPolicy.RELIABLE if policy.reliable else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if policy.transient_local else DurabilityPolicy.VOLATILE,
            )
            self.counts[topic] = 0
            has_header = bool(getattr(msg_class, "__slots__", ())) and msg_class.__slots__[0] == "_header"
            self.create_subscription(msg_class, topic, self._writer_for(topic, connection, has_header), qos, raw=True)
            self.pending.discard(topic)
            self.get_logger().info(f"recording {topic} [{msgtype}], offered {[q.reliability.name for q in offered]}")

    def _resolved(self, topic: str) -> str:
        try:
            return self.resolve_topic_name(topic)
        except Exception as exc:  # rclpy raises its own name errors
            raise ValueError(f"parameter topics: {topic!r} is not a valid ROS topic name ({exc})") from exc

    def _writer_for(self, topic: str, connection: Connection, has_header: bool) -> Any:
        def write(data: bytes) -> None:
            if self.closed:
                return
            if self.record_from_ns and has_header and header_stamp_ns(data) < self.record_from_ns:
                self.skipped += 1
                return
            self._write(self.gate.offer(self.get_clock().now().nanoseconds, (connection, topic, data)))
            if time.monotonic() - self.last_flush >= self.flush_period_s:
                self.flush()
        return write

    def _write(self, ready: list[tuple[int, tuple[Connection, str, bytes]]]) -> None:
        try:
            for stamp_ns, (connection, topic, data) in ready:
                self.writer.write(connection, stamp_ns, data)
                self.counts[topic] += 1
        except BagWriteError as exc:
            self.get_logger().error(f"recording stopped: {exc}")
            self.closed = True

    def flush(self) -> None:
        """Release what the clock gate held once the clock is valid; put the bag on the disk."""
        if self.closed:
            return
        self._write(self.gate.release(self.get_clock().now().nanoseconds))
        self.writer.custom_data.update({
            "atlantis.held_before_clock": str(self.gate.released + len(self.gate.held)),
            "atlantis.dropped_before_clock": str(self.gate.dropped),
            "atlantis.skipped_before_record_from": str(self.skipped),
        })
        try:
            self.writer.flush()
        except BagWriteError as exc:
            self.get_logger().error(f"recording stopped: {exc}")
            self.closed = True
        self.last_flush = time.monotonic()

    def on_shutdown(self) -> None:
        self.close()

    def close(self) -> None:
        if not self.closed:
            self.flush()
            self.closed = True
            if self.gate.held:
                self.get_logger().warning(f"{len(self.gate.held)} messages never saw a valid clock: not written")
            try:
                self.writer.close()
            except BagWriteError as exc:
                self.get_logger().error(str(exc))
            self.get_logger().info(f"closed {self.path}: {self.counts}")

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()  # type: ignore[no-untyped-call]  # rclpy's Node.destroy_node is unannotated


def _qos(profile: QoSProfile) -> Any:
    return qos_record(
        history=int(profile.history), depth=profile.depth, reliability=int(profile.reliability),
        durability=int(profile.durability), deadline_ns=profile.deadline.nanoseconds,
        lifespan_ns=profile.lifespan.nanoseconds, liveliness=int(profile.liveliness),
        liveliness_lease_duration_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def header_stamp_ns(cdr: bytes) -> int:
    """The std_msgs/Header stamp of a serialized message whose first field is its header (CDR, either byte order)."""
    sec, nanosec = struct.unpack_from("<iI" if cdr[1] == 1 else ">iI", cdr, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
