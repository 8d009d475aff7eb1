"""can_frame_generator: puts numbered Heading frames (and, if asked, garbage) on a bus at a set rate.

    can_frame_generator --interface udp_multicast --channel 239.74.163.2 --rate 2000 --seconds 3 \
        [--garbage-fraction 0.1] [--bus-off-every 50] [--send-times out.npy]

Frame k carries yaw_rad = SEQUENCE_START_RAD + (k mod SEQUENCE_LENGTH) * 1e-4 (the DBC's resolution), so a
listener on the bridge's /atlantis/heading knows which frame each message is; `--bus-off-every N` puts a
bus-off error frame (SocketCAN error class CAN_ERR_BUSOFF) on the bus after every N numbered frames (a
healthy bridge loses none of the frames around it); `--send-times` saves
the wall-clock send time of every numbered frame (numpy .npy) for latency figures. For tests and
benchmarks of a bridge; on udp_multicast only inside a private network namespace.
"""

from __future__ import annotations

import argparse
import sys
import time

import can
import numpy as np

from atlantis_can_bridge.core.bus import CAN_ERR_BUSOFF, BusConfig
from atlantis_can_bridge.core.dbc import CanCodec

__all__ = ["main", "sequence_of", "yaw_of", "SEQUENCE_START_RAD", "SEQUENCE_LENGTH"]

SEQUENCE_START_RAD = -3.1
SEQUENCE_STEP_RAD = 1e-4
SEQUENCE_LENGTH = 62000


def yaw_of(k: int) -> float:
    return SEQUENCE_START_RAD + (k % SEQUENCE_LENGTH) * SEQUENCE_STEP_RAD


def sequence_of(yaw_rad: float) -> int:
    """The frame number (mod SEQUENCE_LENGTH) a yaw value came from."""
    return int(round((yaw_rad - SEQUENCE_START_RAD) / SEQUENCE_STEP_RAD))


def without_ros_args(argv: list[str]) -> list[str]:
    """`argv` without the ROS arguments `ros2 run` may add (``--ros-args ... [--]``): this tool is not a node and
    takes none of them; they are ignored, as rclpy's remove_ros_args does for nodes."""
    out, inside = [], False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
        elif inside and arg == "--":
            inside = False
        elif not inside:
            out.append(arg)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="can_frame_generator", description=__doc__.splitlines()[0])
    parser.add_argument("--interface", default="udp_multicast")
    parser.add_argument("--channel", default="239.74.163.2")
    parser.add_argument("--rate", type=float, default=1000.0, help="numbered frames per second")
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--garbage-fraction", type=float, default=0.0, help="extra random frames per numbered frame")
    parser.add_argument("--bus-off-every", type=int, default=0, help="a bus-off error frame after every N numbered frames")
    parser.add_argument("--start-delay-s", type=float, default=0.0, help="wait before the first frame, s")
    parser.add_argument("--send-times", help="save the send time of each numbered frame here (.npy)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(without_ros_args(sys.argv[1:] if argv is None else argv))
    codec = CanCodec()
    frame_id = codec.frame_id("Heading")
    rng = np.random.default_rng(args.seed)
    count = int(args.rate * args.seconds)
    sent = np.zeros(count)
    bus = BusConfig(args.interface, args.channel).open()
    try:
        time.sleep(args.start_delay_s)
        start = time.perf_counter()
        wall0 = time.time() - start
        for k in range(count):
            due = start + k / args.rate
            if (wait := due - time.perf_counter()) > 0.0005:  # pace in bursts of about 1 ms: no busy wait
                time.sleep(wait)
            _, data = codec.encode("Heading", {"yaw_rad": yaw_of(k), "yaw_rate_rad_s": 0.0})
            bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
            sent[k] = wall0 + time.perf_counter()
            if args.bus_off_every and (k + 1) % args.bus_off_every == 0:
                bus.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))
            if args.garbage_fraction and rng.random() < args.garbage_fraction:
                garbage = rng.integers(0, 256, int(rng.integers(0, 9)), dtype=np.uint8).tobytes()
                bus.send(can.Message(arbitration_id=int(rng.integers(0, 0x800)), data=garbage, is_extended_id=False))
        elapsed = time.perf_counter() - start
    finally:
        bus.shutdown()
    if args.send_times:
        np.save(args.send_times, sent)
    print(f"sent {count} numbered frames in {elapsed:.2f} s ({count / elapsed:.0f} frames/s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
