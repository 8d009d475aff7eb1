#!/usr/bin/env python3
"""The Atlantis demo in simulation, run by `make demo`: the paper's workflow end to end.

1. identification passes at three speeds under the pseudo-random pilot,
   each recorded to a rosbag2 bag (MCAP) by the recorder node;
2. `identify` from the bags: OKID + ERA/DC on speed-normalized data -> model;
3. `design`: LQR by Bryson's rule (cost on cross-track, eq. 29) -> LQG controller;
4. closed-loop line following across real node processes over DDS and a
   python-can bus (plant_sim, can_bridge, line_guidance, lqg_controller,
   recorder), in lockstep, in its scenarios (trolling motor at 2 m/s on
   two lines with a turn, at 1.5 and 3 m/s; wing sail in gusty wind; a 0.1 m/s
   cross current; a rudder-trim step), each also with the ILOS baseline
   (ilos_controller) in place of the LQG, scored as STE (from the GPS), TSE
   (true), mean offset, rudder activity and worst excursion, against the
   issue's targets;
5. the kinematic fixed-speed LQR, the velocity-invariant controllers, the LQG
   and ILOS across speeds (section 3), offline on the same plant model.

Runs go two at a time (`--processes`), each in a process and network
namespace of its own, through harness.sweep.run_many (`--backend local`, or
`ray` for Ray tasks); in lockstep the figures do not depend on that or on the
machine's load.

Everything goes to out/demo/ (or --out): bags, model and controller files,
identification report and plots, figures, node logs, summary.json and
summary.txt.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from pathlib import Path

from atlantis_gnc.core.control import ControllerDesign, load_controller
from atlantis_gnc.core.model import load_model
from harness.closed_loop import UDP_MULTICAST_GROUP, Driver
from harness.results_page import try_update_results_page
from harness.workflow import (
    SCORE_KEYS,
    Workflow,
    assess_targets,
    closed_loops,
    demo_scenarios,
    design,
    envelope_table,
    identification_runs,
    identify_model,
    ilos_parameters,
    speed_comparison,
)

ROOT = Path(__file__).resolve().parent.parent
PAPER = {
    "trolling_cross_track_mean_m_below": 0.03, "trolling_cross_track_std_m": [0.10, 0.15],
    "wing_cross_track_std_m_below": 0.30, "navigation_sensor_error_m": 0.36, "true_cross_track_m_below": 1.0,
    "model_order": 4,
}


def controller_summary(design: ControllerDesign) -> dict[str, object]:
    p = {**design.model.provenance, **design.provenance}  # a loaded controller file keeps it with its model
    return {"cross_track_max_m": p.get("cross_track_max_m"), "form": design.form.value,
            "disturbances": list(design.augmentation.names) if design.augmentation is not None else [],
            "margins": p.get("margins"), "k": design.k.tolist()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "demo")
    parser.add_argument("--speed-factor", type=float,
                        help="run free against the wall clock at this many sim seconds per wall second instead of in "
                             "lockstep (the default: as fast as the machine allows, the same result on a busy machine)")
    parser.add_argument("--order", type=int, default=0,
                        help="model order; 0 (the default): the order the data justify, chosen by `identify` on the "
                             "held-out pass (the paper's was 4)")
    parser.add_argument("--cross-track-max-m", type=float,
                        help="Bryson y_max of the LQG design, m (default: the design tool's choice, the smallest that "
                             "keeps a delay margin of one GNC period)")
    parser.add_argument("--kinematic-cross-track-max-m", type=float, default=0.6,
                        help="Bryson y_max of the kinematic LQR designs in the speed comparison, m")
    private = os.environ.get("ATLANTIS_NETNS") == "private"
    parser.add_argument("--can-interface", default="udp_multicast" if private else "virtual",
                        help="bus between plant_sim and can_bridge: udp_multicast (private namespace only), socketcan "
                             "(with --can-channel vcan0) or virtual (the two in one process); default: udp_multicast "
                             "inside the private namespace, else virtual")
    parser.add_argument("--can-channel", help="default: the udp_multicast group, or 'atlantis' for virtual")
    parser.add_argument("--pass-length-m", type=float, default=250.0, help="length of an identification pass, m")
    parser.add_argument("--scenario-s", type=float, default=130.0,
                        help="sim duration of the single-line scenarios, s (scored from 40 s on)")
    parser.add_argument("--processes", type=int, default=2,
                        help="simulated runs side by side, each in a network namespace of its own (1: one at a time)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="where those runs go: this machine's processes (the default), or Ray tasks on a local "
                             "Ray instance (which takes tens of seconds to start)")
    parser.add_argument("--live", action="store_true",
                        help="start the live view with each closed loop (Foxglove on ws://127.0.0.1:8765; runs one at "
                             "a time). Outside the private namespace, e.g. `python3 scripts/atlantis.py run -- python3 "
                             "scripts/demo.py --live`, so that a Foxglove app on this machine can connect")
    args = parser.parse_args(argv)
    if args.live and private:
        print("[demo] note: inside the private network namespace the live view is reachable only from within it",
              flush=True)
    out: Path = args.out
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    started = time.monotonic()
    channel = args.can_channel or (UDP_MULTICAST_GROUP if args.can_interface == "udp_multicast" else "atlantis")
    w = Workflow(out=out, params_dir=ROOT / "params", speed_factor=args.speed_factor,
                 domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")), can_interface=args.can_interface,
                 can_channel=channel, log=lambda s: print(s, flush=True),
                 processes=1 if args.live else args.processes, live=args.live, backend=args.backend)
    w.say(f"outputs in {out}; network: {os.environ.get('ATLANTIS_NETNS', 'unknown')} namespace; "
          f"CAN: {args.can_interface}:{channel}")

    bags = identification_runs(w, [1.5, 2.5, 3.5], length_m=args.pass_length_m)
    model_file = identify_model(w, bags, order=args.order or None)
    controller_file = design(w, model_file, cross_track_max_m=args.cross_track_max_m)
    model = load_model(model_file)

    scenarios = demo_scenarios(scenario_s=args.scenario_s)
    entries = closed_loops(w, [(s, Driver.CONTROLLER, controller_file) for s in scenarios]
                           + [(s, Driver.ILOS, None) for s in scenarios])
    runs = {s.name: e for s, e in zip(scenarios, entries[:len(scenarios)], strict=True)}
    ilos = {s.name: e for s, e in zip(scenarios, entries[len(scenarios):], strict=True)}
    w.say("section 3: fixed-speed against velocity-invariant controllers and ILOS across speeds (offline, same plant)")
    comparison = speed_comparison(w, load_controller(controller_file), speeds_mps=[1.0, 2.0, 4.0, 6.0, 8.0, 10.0],
                                  ilos=ilos_parameters(w.params_dir),
                                  kinematic_cross_track_max_m=args.kinematic_cross_track_max_m)
    targets = assess_targets(runs, ilos, comparison)
    envelope, envelope_lines = envelope_table(w)

    summary = {
        "model_order": model.n_states,
        "model": {"file": str(model_file), "observer_order_p": model.provenance.get("observer_order_p"),
                  "observer_gain": model.provenance.get("observer_gain"),
                  "hankel_singular_values": list(model.hankel_singular_values[:8]),
                  "normalization": model.normalization.name.lower(), "bags": [str(b) for b in bags],
                  "order_choice": model.provenance.get("order_choice"),
                  "held_out_windowed_fit_pct": model.provenance.get("held_out_windowed_fit_pct")},
        "controller": {"file": str(controller_file), **controller_summary(load_controller(controller_file))},
        "pace": w.describe_pace(),
        "scenarios": {s.name: s.title for s in scenarios},
        "runs": runs,
        "ilos": ilos,
        "targets": targets,
        "speed_comparison": comparison,
        "envelope": envelope,
        "paper": PAPER,
        "total_wall_s": time.monotonic() - started,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    text = [
        "Atlantis GNC demo (simulation): identification from bags, LQG line following",
        f"model: order {model.n_states} from {len(bags)} bags (OKID p = {model.provenance.get('observer_order_p')}, "
        f"ERA/DC, {model.normalization.name.lower()} speed normalization); report in identification/report.txt",
        f"order: {model.provenance.get('order_choice') or 'given with --order'}; held-out 20 s windowed fit "
        f"(Y, psi, delta) {model.provenance.get('held_out_windowed_fit_pct')} %",
    ]
    text.append(f"{'scenario':<14} {'ctrl':<5} {'STE mean':>9} {'STE std':>8} {'TSE std':>8} {'nav std':>8} "
                f"{'offset':>8} {'worst':>6} {'rudder':>7} {'at limit':>8}")
    for s in scenarios:
        for label, entry in (("LQG", runs[s.name]), ("ILOS", ilos[s.name])):
            text.append(
                f"{s.name:<14} {label:<5} {entry['cross_track_mean_m']:>+9.3f} {entry['cross_track_std_m']:>8.3f} "
                f"{entry['true_cross_track_std_m']:>8.3f} {entry['navigation_error_std_m']:>8.3f} {entry['offset_m']:>+8.3f} "
                f"{entry['worst_cross_track_m']:>6.2f} {entry['rudder_angle_std_deg']:>6.2f}d "
                f"{100 * entry['rate_limited_fraction']:>7.1f}%")
    text.append("(m; STE from the GPS, TSE true, nav std: the GPS error across the line; offset: mean STE, the trim step's "
                "from 40 s after the step; worst: largest |STE| after settling; rudder: std of the angle; at limit: "
                "commands at the rate limit)")
    for name, entry in runs.items():
        text.append(f"{name}: speed {entry['speed_min_mps']:.1f}-{entry['speed_max_mps']:.1f} m/s; {entry['pace']}, "
                    f"{entry['lockstep_timeouts']} lockstep timeouts, {entry['warn_diagnostics_while_tracking']} WARN/STALE "
                    f"diagnostics and {entry['safe_holds_while_tracking']} safe holds while tracking"
                    + (f"; wind {entry['wind_min_mps']:.1f}-{entry['wind_max_mps']:.1f} m/s "
                       f"({100 * entry['wind_variation']:.0f} % of its mean)" if "wind_mean_mps" in entry else ""))
    met = sum(1 for x in targets if x["met"])
    text.append(f"targets: {met} of {len(targets)} met")
    for x in targets:
        if not x["met"]:
            text.append(f"  missed: {x['target']}: {x['value']:.3f} (by {x['miss']:.3f})")
    text.append("paper: STE mean < 0.03 m, std 0.10-0.15 m (trolling), < 0.30 m (wing); TSE < 1 m with 0.36 m sensor error")
    for label, values in comparison["cross_track_std_m"].items():
        text.append(f"{label}: STE std by speed " + ", ".join(
            f"{v:g} m/s {'unstable' if s == float('inf') else f'{s:.3f} m'}" for v, s in zip(comparison["speeds_mps"], values, strict=True)))
    text.extend(envelope_lines)
    text.append(f"figures in {out / 'figures'}")
    # summary.txt holds only what the runs computed: in lockstep it is the same on a busy machine as on an
    # idle one. How long it took goes beside it.
    (out / "summary.txt").write_text("\n".join(text) + "\n")
    timing = (f"total {summary['total_wall_s']:.0f} s wall, {w.processes} run(s) at a time; closed loops at "
              + ", ".join(f"{name} {entry['real_time_factor']:.1f}x" for name, entry in runs.items())
              + " real time (LQG), " + ", ".join(f"{name} {entry['real_time_factor']:.1f}x" for name, entry in ilos.items())
              + " (ILOS)")
    (out / "timing.txt").write_text(timing + "\n")
    for line in [*text, timing]:
        w.say(line)
    ok = all(isinstance(entry[k], float) for entry in (*runs.values(), *ilos.values()) for k in SCORE_KEYS)
    if ok:  # the results page (docs/results.md); a page that cannot be written is a warning, never a failed demo
        options = " ".join(sys.argv[1:] if argv is None else argv) or "none (the defaults)"
        page_text = "\n".join(f"targets (our LQG): {met} of {len(targets)} met" if line.startswith("targets (")
                              else line.replace(f"{ROOT}/", "") for line in text)  # repository paths, relative
        try_update_results_page("demo", "The demo (`make demo`)",
                                f"Options: {options}. The figures of `summary.txt`:\n\n```text\n{page_text}\n```\n\nWall clock: {timing}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
