#!/usr/bin/env python3
"""The onboard graph on the real boat: can_bridge, line_guidance, lqg_controller (or the identification pilot), recorder.

    python3 scripts/atlantis.py boat -- --controller controller.yaml --line 36.80 -121.80 36.80 -121.79
    python3 scripts/atlantis.py boat -- --pilot --line ... --record bags/pass_2mps     # identification passes

No simulator: the bridge talks to the boat's modules on a real CAN interface
(socketcan can0 by default; set it up first with
`ip link set can0 up type can bitrate 1000000`). Every node uses its file in
params/ and runs on the wall clock; each can also be started alone with
`ros2 run <package> <node> --ros-args --params-file params/<node>.yaml`.
Ctrl-C stops the graph; the controller and the bridge send their safe
commands as they stop. A GNC node that dies (bridge, guidance, controller,
pilot) is restarted by the supervisor (atlantis_ros.graph: after 0.1 s,
doubling per death up to 5 s; at most `--max-restarts` within
`--restart-window-s`), each death and restart logged to `graph.log` beside the
node logs and to stderr; while it is gone the bridge's failsafe covers for a
controller or guidance (MODE_SAFE: the rudder to centre at a bounded rate),
and the actuator's own DBC contract for the bridge (it centres the rudder
after 0.3 s without a valid frame). When the limit is reached, or a node
exits with a configuration error (exit 2), the graph is stopped and the script
exits 1. A recorder that dies is not restarted (its bag would exist) and the
boat goes on without it. `--namespace /boat2` puts every node's topics and
services there (default /atlantis), for a second boat on the same DDS domain.
"""

from __future__ import annotations

import argparse
import sys
from datetime import datetime, timezone
from pathlib import Path

from atlantis_ros.errors import NamespaceError
from atlantis_ros.graph import GraphError, NodeSpec, RestartPolicy, node_graph
from atlantis_ros.names import BOAT_NAMESPACE, namespace_of

ROOT = Path(__file__).resolve().parent.parent
PARAMS = ROOT / "params"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    parser.add_argument("--channel", default="can0", help="CAN channel (default can0)")
    parser.add_argument("--line", nargs=4, type=float, action="append", metavar=("LAT_A", "LON_A", "LAT_B", "LON_B"),
                        help="a line of the mission, degrees; repeat for more (or set lines later with <namespace>/set_mission)")
    parser.add_argument("--loop", action="store_true", help="start the mission again after its last line")
    parser.add_argument("--namespace", default=BOAT_NAMESPACE, help="the boat's namespace (default atlantis)")
    driver = parser.add_mutually_exclusive_group(required=True)
    driver.add_argument("--controller", type=Path, help="controller file from atlantis-design")
    driver.add_argument("--pilot", action="store_true", help="drive identification passes instead of controlling")
    parser.add_argument("--record", type=Path, help="bag directory (default out/boat/<UTC time>)")
    parser.add_argument("--no-record", action="store_true")
    parser.add_argument("--logs", type=Path, default=ROOT / "out" / "boat" / "logs")
    parser.add_argument("--duration-s", type=float, default=0.0, help="stop after this long (0: until Ctrl-C)")
    parser.add_argument("--max-restarts", type=int, default=5, help="restarts of one node allowed within the window "
                        "(default 5; 0: a death stops the graph)")
    parser.add_argument("--restart-window-s", type=float, default=60.0, help="window of --max-restarts, s (default 60)")
    args = parser.parse_args(argv)
    if args.controller is not None and not args.controller.is_file():
        parser.error(f"--controller {args.controller}: no such file")
    try:
        policy = RestartPolicy(max_restarts=args.max_restarts, window_s=args.restart_window_s)
    except ValueError as exc:
        parser.error(f"--max-restarts/--restart-window-s: {exc}")
    recorder_policy = RestartPolicy(max_restarts=0, required=False)
    try:
        namespace = namespace_of(args.namespace)
    except NamespaceError as exc:
        parser.error(f"--namespace: {exc}")

    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    lines = [v for line in (args.line or []) for v in line] or [0.0]
    try:
        with node_graph(args.logs / stamp, policy=policy) as graph:
            if not args.no_record:
                bag = args.record or ROOT / "out" / "boat" / stamp
                graph.start(NodeSpec("atlantis_gnc", "recorder", [PARAMS / "recorder.yaml"], {"output": str(bag)},
                                     namespace=namespace),
                            recorder_policy)
                print(f"[boat] recording to {bag}", flush=True)
            graph.start(NodeSpec("atlantis_can_bridge", "can_bridge", [PARAMS / "can_bridge.yaml"],
                                 {"interface": args.interface, "channel": args.channel}, namespace=namespace))
            graph.start(NodeSpec("atlantis_gnc", "line_guidance", [PARAMS / "line_guidance.yaml"],
                                 {"lines": lines, "loop": args.loop}, namespace=namespace))
            if args.pilot:
                graph.start(NodeSpec("atlantis_gnc", "identification_pilot", [PARAMS / "identification_pilot.yaml"],
                                     namespace=namespace))
            else:
                graph.start(NodeSpec("atlantis_gnc", "lqg_controller", [PARAMS / "lqg_controller.yaml"],
                                     {"controller_file": str(args.controller.resolve())}, namespace=namespace))
            print(f"[boat] {', '.join(graph.processes)} running on {args.interface}:{args.channel}; "
                  f"logs in {args.logs / stamp}; Ctrl-C stops", flush=True)
            print(f"[boat] pids: {({label: p.pid for label, p in graph.processes.items()})}", flush=True)
            graph.supervise_until_stopped(duration_s=args.duration_s)
        codes = graph.stop()
    except GraphError as exc:
        print(f"[boat] {exc}", file=sys.stderr, flush=True)
        return 1
    print(f"[boat] restarts: {graph.restart_counts}", flush=True)
    print(f"[boat] stopped: {codes}", flush=True)
    return 0 if all(code == 0 for code in codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
