#!/usr/bin/env python3
"""The onboard graph on the real boat: can_bridge, line_guidance, lqg_controller (or the identification pilot), recorder.

    python3 scripts/atlantis.py boat -- --controller controller.yaml --line 36.80 -121.80 36.80 -121.79
    python3 scripts/atlantis.py boat -- --pilot --line ... --record bags/pass_2mps     # identification passes

No simulator: the bridge talks to the boat's modules on a real CAN interface
(socketcan can0 by default; set it up first with
`ip link set can0 up type can bitrate 1000000`). Every node uses its file in
params/ and runs on the wall clock; each can also be started alone with
`ros2 run <package> <node> --ros-args --params-file params/<node>.yaml`.
Ctrl-C stops the graph; the controller and the bridge send the hold command
as they stop. When a node dies the graph is stopped and the script exits 1
(the bridge's watchdog and the actuator's own timeout hold the rudder).
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from atlantis_gnc.graph import GraphError, NodeSpec, node_graph

ROOT = Path(__file__).resolve().parent.parent
PARAMS = ROOT / "params"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    parser.add_argument("--channel", default="can0", help="CAN channel (default can0)")
    parser.add_argument("--line", nargs=4, type=float, action="append", metavar=("LAT_A", "LON_A", "LAT_B", "LON_B"),
                        help="a line of the mission, degrees; repeat for more (or set lines later with /atlantis/set_mission)")
    parser.add_argument("--loop", action="store_true", help="start the mission again after its last line")
    driver = parser.add_mutually_exclusive_group(required=True)
    driver.add_argument("--controller", type=Path, help="controller file from atlantis-design")
    driver.add_argument("--pilot", action="store_true", help="drive identification passes instead of controlling")
    parser.add_argument("--record", type=Path, help="bag directory (default out/boat/<UTC time>)")
    parser.add_argument("--no-record", action="store_true")
    parser.add_argument("--logs", type=Path, default=ROOT / "out" / "boat" / "logs")
    parser.add_argument("--duration-s", type=float, default=0.0, help="stop after this long (0: until Ctrl-C)")
    args = parser.parse_args(argv)
    if args.controller is not None and not args.controller.is_file():
        parser.error(f"--controller {args.controller}: no such file")

    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    stop = {"now": False}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.update(now=True))
    lines = [v for line in (args.line or []) for v in line] or [0.0]
    started = time.monotonic()
    try:
        with node_graph(args.logs / stamp) as graph:
            if not args.no_record:
                bag = args.record or ROOT / "out" / "boat" / stamp
                graph.start(NodeSpec("atlantis_gnc", "recorder", [PARAMS / "recorder.yaml"], {"output": str(bag)}))
                print(f"[boat] recording to {bag}", flush=True)
            graph.start(NodeSpec("atlantis_can_bridge", "can_bridge", [PARAMS / "can_bridge.yaml"],
                                 {"interface": args.interface, "channel": args.channel}))
            graph.start(NodeSpec("atlantis_gnc", "line_guidance", [PARAMS / "line_guidance.yaml"],
                                 {"lines": lines, "loop": args.loop}))
            if args.pilot:
                graph.start(NodeSpec("atlantis_sim", "identification_pilot", [PARAMS / "identification_pilot.yaml"]))
            else:
                graph.start(NodeSpec("atlantis_gnc", "lqg_controller", [PARAMS / "lqg_controller.yaml"],
                                     {"controller_file": str(args.controller.resolve())}))
            print(f"[boat] {', '.join(graph.processes)} running on {args.interface}:{args.channel}; "
                  f"logs in {args.logs / stamp}; Ctrl-C stops", flush=True)
            while not stop["now"] and not (args.duration_s and time.monotonic() - started > args.duration_s):
                graph.check_alive()
                time.sleep(0.2)
        codes = graph.stop()
    except GraphError as exc:
        print(f"[boat] {exc}", file=sys.stderr, flush=True)
        return 1
    print(f"[boat] stopped: {codes}", flush=True)
    return 0 if all(code == 0 for code in codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
