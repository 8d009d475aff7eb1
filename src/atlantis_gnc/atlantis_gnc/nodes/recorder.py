"""recorder: writes chosen topics to a rosbag2 bag (rosbags Writer), as `ros2 bag record` would.

Parameters name the bag directory, the storage (mcap or sqlite3) and the
topics. Each topic is subscribed to as serialized data (no decoding) once
its type is known from the graph; the connection stores the type's full
message definition (ours from atlantis_msgs, the rest from ROS 2 Jazzy), so
any rosbag2 reader can open the bag. The bag is closed (metadata.yaml
written) on shutdown; a bag killed before that is not readable and is
refused by `identify`.
"""

from __future__ import annotations

import importlib
import struct
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.errors import WriterError
from std_msgs.msg import Empty

from atlantis_gnc.core.bags import atlantis_typestore
from atlantis_gnc.ros import ParameterSpec, declare_parameters, run_node

__all__ = ["RecorderNode", "main", "PARAMETERS", "IDENTIFICATION_TOPICS"]

IDENTIFICATION_TOPICS = [
    "/atlantis/track_error", "/atlantis/rudder/command", "/atlantis/gps/fix", "/atlantis/gps/velocity",
    "/atlantis/heading", "/atlantis/rudder/angle", "/atlantis/water_speed",
]
"""What an identification pass needs, and the raw sensors behind it."""

PARAMETERS = (
    ParameterSpec("output", "", "bag directory to create (must not exist)", read_only=True),
    ParameterSpec("storage", "mcap", "rosbag2 storage: mcap or sqlite3", read_only=True),
    ParameterSpec("topics", IDENTIFICATION_TOPICS, "topics to record", read_only=True),
    ParameterSpec("discovery_period_s", 0.5, "how often to look for the types of topics not yet seen, s (wall)", 0.05, 10.0, read_only=True),
    ParameterSpec("queue_depth", 1000, "subscription queue depth", 1, 100000, read_only=True),
    ParameterSpec("announce_wired", "", "once every recorded topic's subscription has matched a publisher, create a "
                  "publisher on this topic (std_msgs/Empty), so that a simulator can wait for it; empty: no", read_only=True),
    ParameterSpec("record_from_s", 0.0, "messages whose header stamp is earlier are not written (counted), s; "
                  "e.g. the start-up of a simulation, so that every run's bag begins at the same sample", 0.0, 1e10, read_only=True),
)

_STORAGE = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}


class RecorderNode(Node):
    def __init__(self, **node_options: Any) -> None:
        super().__init__("recorder", **node_options)
        p = declare_parameters(self, PARAMETERS)
        if not p["output"]:
            raise ValueError("parameter output (the bag directory) is required")
        if p["storage"] not in _STORAGE:
            raise ValueError(f"parameter storage must be one of {sorted(_STORAGE)}; found {p['storage']!r}")
        self.typestore = atlantis_typestore()
        self.path = Path(p["output"])
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.writer = Writer(self.path, version=9, storage_plugin=_STORAGE[p["storage"]])
            self.writer.open()
        except WriterError as exc:
            raise ValueError(f"cannot create the bag {self.path}: {exc}") from exc
        self.pending = set(p["topics"])
        self.counts: dict[str, int] = {}
        self.depth = p["queue_depth"]
        self.closed = False
        self.record_from_ns = round(p["record_from_s"] * 1e9)
        self.skipped = 0
        self.p = p
        self.announced: Any = None
        self.create_timer(p["discovery_period_s"], self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(0.01, self.announce_when_wired, clock=Clock(clock_type=ClockType.STEADY_TIME))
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
        self.announce_when_wired()
        if not self.pending:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic not in self.pending or not types:
                continue
            msgtype = types[0]
            try:
                connection = self.writer.add_connection(topic, msgtype, typestore=self.typestore)
                package, _, name = msgtype.split("/")
                msg_class = getattr(importlib.import_module(f"{package}.msg"), name)
            except (WriterError, KeyError, ImportError, AttributeError, ValueError) as exc:
                self.get_logger().error(f"cannot record {topic} ({msgtype}): {exc}")
                self.pending.discard(topic)
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            reliable = bool(publishers) and all(
                info.qos_profile.reliability == ReliabilityPolicy.RELIABLE for info in publishers
            )
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
            self.counts[topic] = 0
            has_header = bool(getattr(msg_class, "__slots__", ())) and msg_class.__slots__[0] == "_header"
            self.create_subscription(msg_class, topic, self._writer_for(topic, connection, has_header), qos, raw=True)
            self.pending.discard(topic)
            self.get_logger().info(f"recording {topic} [{msgtype}]")

    def _writer_for(self, topic: str, connection: Any, has_header: bool) -> Any:
        def write(data: bytes) -> None:
            if self.closed:
                return
            if self.record_from_ns and has_header and header_stamp_ns(data) < self.record_from_ns:
                self.skipped += 1
                return
            self.writer.write(connection, self.get_clock().now().nanoseconds, data)
            self.counts[topic] += 1
        return write

    def on_shutdown(self) -> None:
        self.close()

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.writer.close()
            self.get_logger().info(f"closed {self.path}: {self.counts}")

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def header_stamp_ns(cdr: bytes) -> int:
    """The std_msgs/Header stamp of a serialized message whose first field is its header (CDR, either byte order)."""
    sec, nanosec = struct.unpack_from("<iI" if cdr[1] == 1 else ">iI", cdr, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
