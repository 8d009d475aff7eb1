#!/usr/bin/env python3
"""A simulated boat, by hand: plant_sim, the onboard graph and (optionally) the recorder, in one namespace.

    python3 scripts/atlantis.py sim -- --controller controller.yaml --line 36.80 -121.80 36.80 -121.79
    python3 scripts/atlantis.py sim -- --ilos --namespace /boat2 --line ...        # a second boat beside the first
    python3 scripts/atlantis.py sim -- --pilot --record bags/pass_2mps --line ...  # an identification pass

The graph the demo flies, started as a user would and left running (Ctrl-C
stops it; `--duration-s` stops it after that much wall time). Every node gets
its file in params/ and then params/sim.yaml (use_sim_time, the simulated
bus). Outside the default namespace (/atlantis) each node is also remapped
so that the boat has its own /clock and /diagnostics
(atlantis_ros.names.boat_sim_remaps: `/clock:=/boat2/clock`,
`/diagnostics:=/boat2/diagnostics`): two simulators on one /clock refuse to
run (plant_sim exits 2 naming the other publisher). The bus is python-can's
virtual one by default, with the simulator and the bridge in one process
(sim_with_bridge), so nothing leaves this machine and the ROS 2 command line
on it sees the boat; `--bus udp_multicast` runs them as two processes, only
inside the private network namespace (`scripts/atlantis.py netns -- ...`).
The simulator runs in lockstep (each GNC step waits for its command) unless
`--speed-factor` sets a free-running pace. With `--record` it starts once the
recorder says every topic it records is matched, so the bag holds every
sample from the first step on.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from atlantis_ros.errors import NamespaceError  # noqa: E402
from atlantis_ros.graph import NEVER, GraphError, NodeSpec, RestartPolicy, node_graph  # noqa: E402
from atlantis_ros.names import BOAT_NAMESPACE, boat_sim_remaps, namespace_of  # noqa: E402
from harness.closed_loop import RECORDER_WIRED, UDP_MULTICAST_GROUP  # noqa: E402

PARAMS = ROOT / "params"
SIM_OVERLAY = PARAMS / "sim.yaml"
CHAIN = ("gps/fix=1", "track_error=1", "rudder/command=1")
"""The simulator starts once the GNC chain listens: guidance to the fixes, the controller to the track errors and the
bridge to the commands (plant_sim's start_after_subscribers)."""
VIRTUAL_CHANNEL = "sim_boat"
"""python-can virtual channel of the one-process simulator and bridge (a name inside that process)."""


def node_specs(args: argparse.Namespace, namespace: str, bag: Path | None) -> list[tuple[NodeSpec, RestartPolicy | None]]:
    """The boat's processes in start order, each in `namespace` with the simulated boat's remaps."""
    lines = [v for line in (args.line or []) for v in line] or [0.0]
    one_process = args.bus == "virtual"
    bus = {"interface": args.bus, "channel": VIRTUAL_CHANNEL if one_process else UDP_MULTICAST_GROUP}
    specs: list[tuple[NodeSpec, RestartPolicy | None]] = []
    if bag is not None:
        specs.append((NodeSpec("atlantis_gnc", "recorder", [PARAMS / "recorder.yaml", SIM_OVERLAY],
                               {"output": str(bag), "announce_wired": RECORDER_WIRED}),
                      RestartPolicy(max_restarts=0, required=False)))
    if not one_process:
        specs.append((NodeSpec("atlantis_can_bridge", "can_bridge", [PARAMS / "can_bridge.yaml", SIM_OVERLAY], bus), None))
    specs.append((NodeSpec("atlantis_gnc", "line_guidance", [PARAMS / "line_guidance.yaml", SIM_OVERLAY],
                           {"lines": lines, "loop": args.loop}), None))
    if args.pilot:
        specs.append((NodeSpec("atlantis_gnc", "identification_pilot", [PARAMS / "identification_pilot.yaml", SIM_OVERLAY]),
                      None))
    elif args.ilos:
        specs.append((NodeSpec("atlantis_gnc", "ilos_controller", [PARAMS / "ilos_controller.yaml", SIM_OVERLAY]), None))
    else:
        specs.append((NodeSpec("atlantis_gnc", "lqg_controller", [PARAMS / "lqg_controller.yaml", SIM_OVERLAY],
                               {"controller_file": str(args.controller.resolve())}), None))
    listeners = len(specs) + int(one_process)  # the sim-time nodes: all above, and the bridge inside sim_with_bridge
    plant = {**bus, "start_after_clock_subscribers": listeners, "start_after_subscribers": list(CHAIN),
             **({"lockstep": False, "speed_factor": args.speed_factor} if args.speed_factor else {"lockstep": True}),
             **({"plant_variation_file": args.plant} if args.plant else {}),
             **({"start_after_publishers": [f"{RECORDER_WIRED}=1"]} if bag is not None else {}),
             **({"origin_latitude_deg": lines[0], "origin_longitude_deg": lines[1]} if len(lines) >= 4 else {})}
    if one_process:
        specs.append((NodeSpec("atlantis_sim", "sim_with_bridge",
                               [PARAMS / "plant_sim.yaml", PARAMS / "can_bridge.yaml", SIM_OVERLAY], plant), NEVER))
    else:
        specs.append((NodeSpec("atlantis_sim", "plant_sim", [PARAMS / "plant_sim.yaml", SIM_OVERLAY], plant), NEVER))
    remaps = tuple(boat_sim_remaps(namespace))
    return [(replace(spec, namespace=namespace, remaps=remaps), policy) for spec, policy in specs]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--line", nargs=4, type=float, action="append", metavar=("LAT_A", "LON_A", "LAT_B", "LON_B"),
                        help="a line of the mission, degrees; repeat for more (or set lines later with <namespace>/set_mission)")
    parser.add_argument("--loop", action="store_true", help="start the mission again after its last line")
    parser.add_argument("--namespace", default=BOAT_NAMESPACE, help="the boat's namespace (default atlantis)")
    driver = parser.add_mutually_exclusive_group(required=True)
    driver.add_argument("--controller", type=Path, help="controller file from atlantis-design")
    driver.add_argument("--ilos", action="store_true", help="steer with the ILOS baseline (params/ilos_controller.yaml)")
    driver.add_argument("--pilot", action="store_true", help="drive identification passes instead of controlling")
    parser.add_argument("--plant", default="", help="plant variation: a preset of params/plants/ or a file (default nominal)")
    parser.add_argument("--bus", choices=("virtual", "udp_multicast"), default="virtual",
                        help="the simulated CAN bus (default virtual: simulator and bridge in one process)")
    parser.add_argument("--speed-factor", type=float, default=0.0,
                        help="free-running at this many sim seconds per wall second (default 0: lockstep)")
    parser.add_argument("--record", type=Path, help="record the run to this bag directory")
    parser.add_argument("--logs", type=Path, default=ROOT / "out" / "sim" / "logs")
    parser.add_argument("--duration-s", type=float, default=0.0, help="stop after this long, wall s (0: until Ctrl-C)")
    args = parser.parse_args(argv)
    if args.controller is not None and not args.controller.is_file():
        parser.error(f"--controller {args.controller}: no such file")
    if args.speed_factor < 0:
        parser.error(f"--speed-factor must be positive (0: lockstep); found {args.speed_factor:g}")
    try:
        namespace = namespace_of(args.namespace)
    except NamespaceError as exc:
        parser.error(f"--namespace: {exc}")
    if args.bus == "udp_multicast" and not _private_network():
        parser.error("--bus udp_multicast: CAN traffic must stay on this machine; run inside the private network "
                     "namespace (python3 scripts/atlantis.py netns -- python3 scripts/sim_boat.py ...), or use the "
                     "virtual bus")
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    logs = args.logs / stamp
    try:
        with node_graph(logs, policy=RestartPolicy(max_restarts=0)) as graph:
            for spec, policy in node_specs(args, namespace, args.record):
                graph.start(spec, policy)
            remaps = boat_sim_remaps(namespace)
            print(f"[sim] {', '.join(graph.processes)} in {namespace}"
                  + (f" (remapped: {', '.join(remaps)})" if remaps else "")
                  + f"; logs in {logs}; Ctrl-C stops", flush=True)
            graph.supervise_until_stopped(duration_s=args.duration_s)
        codes = graph.stop()
    except GraphError as exc:
        print(f"[sim] {exc}", file=sys.stderr, flush=True)
        return 1
    print(f"[sim] stopped: {codes}", flush=True)
    return 0 if all(code == 0 for code in codes.values()) else 1


def _private_network() -> bool:
    """Whether this process sees loopback alone (the private network namespace of scripts/atlantis.py netns)."""
    lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    return {line.split(":", 1)[0].strip() for line in lines} == {"lo"}


if __name__ == "__main__":
    sys.exit(main())
