"""Benchmark: can_bridge decode-and-publish rate and latency against raw python-can (issue 4).

Three processes on a udp_multicast bus inside the private network namespace:
the frame generator (numbered Heading frames at a set rate), a raw python-can
receiver (this script again, `--raw`), and the can_bridge node; this process
subscribes to /atlantis/heading. Per offered rate it prints what the raw
receiver and the bridge got, the loss, and the latency from the frame's send
to its message arriving on the topic (median, p99). Run with `make bench` or
`python3 scripts/atlantis.py bench can_bridge`.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RATES = (1000, 2000, 4000, 8000, 12000)
SECONDS = 3.0


def raw_receiver(out: str, seconds: float) -> int:
    import can

    from atlantis_can_bridge.core.dbc import CanCodec
    from atlantis_can_bridge.tools.frame_generator import sequence_of
    from atlantis_sim.closed_loop import UDP_MULTICAST_GROUP

    codec = CanCodec()
    heading = codec.frame_id("Heading")
    bus = can.Bus(interface="udp_multicast", channel=UDP_MULTICAST_GROUP)
    rows = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.1)
        if msg is not None and msg.arbitration_id == heading:
            rows.append((sequence_of(codec.decode(msg.arbitration_id, bytes(msg.data)).signals["yaw_rad"]), time.time()))
    bus.shutdown()
    np.save(out, np.array(rows).reshape(-1, 2))
    return 0


def main() -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from atlantis_can_bridge.tools.frame_generator import sequence_of
    from atlantis_gnc.graph import NodeSpec, executable_path, node_graph
    from atlantis_msgs.msg import Heading
    from atlantis_sim.closed_loop import UDP_MULTICAST_GROUP

    if os.environ.get("ATLANTIS_NETNS") != "private":
        print("run inside the private network namespace: python3 scripts/atlantis.py bench can_bridge", file=sys.stderr)
        return 2
    root = Path(__file__).resolve().parents[1]
    work = Path(tempfile.mkdtemp(prefix="bench_can_"))
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    node = Node("bench", context=context)
    received: list[tuple[int, float]] = []
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100000, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Heading, "/atlantis/heading", lambda m: received.append((sequence_of(m.yaw_rad), time.time())), qos)
    published = {"frames": 0}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "can_bridge: HEADING":
                published["frames"] = int({kv.key: kv.value for kv in status.values}["frames"])

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    print(f"{'offered/s':>10} {'raw got':>8} {'raw loss':>8} {'bridge pub':>10} {'pub loss':>8} {'here got':>8} "
          f"{'here loss':>9} {'lat p50 ms':>10} {'lat p99 ms':>10}")
    try:
        with node_graph(work / "logs") as graph:
            graph.start(NodeSpec("atlantis_can_bridge", "can_bridge", [root / "params" / "can_bridge.yaml"],
                                 {"interface": "udp_multicast", "channel": UDP_MULTICAST_GROUP}))
            deadline = time.monotonic() + 15
            while node.count_publishers("/atlantis/heading") == 0 and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            for rate in RATES:
                received.clear()
                before = published["frames"]
                raw_file, sent_file = work / f"raw_{rate}.npy", work / f"sent_{rate}.npy"
                raw = subprocess.Popen([sys.executable, __file__, "--raw", str(raw_file), str(SECONDS + 3.0)])
                gen = subprocess.Popen([str(executable_path("atlantis_can_bridge", "can_frame_generator")),
                                        "--rate", str(rate), "--seconds", str(SECONDS), "--start-delay-s", "1.0",
                                        "--send-times", str(sent_file), "--channel", UDP_MULTICAST_GROUP],
                                       stderr=subprocess.DEVNULL)
                end = time.monotonic() + SECONDS + 5.0
                while time.monotonic() < end:
                    executor.spin_once(timeout_sec=0.01)
                gen.wait()
                raw.wait()
                graph.check_alive()
                sent = np.load(sent_file)
                raw_rows = np.load(raw_file)
                count = sent.size
                got = np.array(received).reshape(-1, 2)
                seq = got[:, 0].astype(int) if got.size else np.zeros(0, int)
                valid = seq < count
                latency = (got[valid, 1] - sent[seq[valid]]) * 1e3
                bridge = published["frames"] - before
                print(f"{count / SECONDS:10.0f} {raw_rows.shape[0]:8d} {1 - raw_rows.shape[0] / count:8.1%} "
                      f"{bridge:10d} {1 - bridge / count:8.1%} "
                      f"{np.unique(seq).size:8d} {1 - np.unique(seq).size / count:9.1%} "
                      f"{np.median(latency) if latency.size else np.nan:10.2f} "
                      f"{np.percentile(latency, 99) if latency.size else np.nan:10.2f}", flush=True)
    finally:
        rclpy.try_shutdown(context=context)
    print("raw: a python-can udp_multicast receiver decoding through the DBC; bridge pub: frames the bridge decoded "
          "and published (its diagnostics); here: messages received by this process on /atlantis/heading; "
          "latency: generator send -> message received here")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--raw", nargs=2, metavar=("OUT", "SECONDS"))
    args = parser.parse_args()
    sys.exit(raw_receiver(args.raw[0], float(args.raw[1])) if args.raw else main())
