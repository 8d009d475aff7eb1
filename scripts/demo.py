#!/usr/bin/env python3
"""The Atlantis demo in simulation, run by `make demo`: the paper's workflow end to end.

1. identification passes at three speeds under the pseudo-random pilot,
   each recorded to a rosbag2 bag (MCAP) by the recorder node;
2. `identify` from the bags: OKID + ERA/DC on speed-normalized data -> model;
3. `design`: LQR by Bryson's rule (cost on cross-track, eq. 29) -> LQG controller;
4. closed-loop line following across real node processes over DDS and a
   python-can bus (plant_sim, can_bridge, line_guidance, lqg_controller,
   recorder): under the trolling motor (two lines with a turn) and under the
   wing sail in gusty wind, each scored as STE (from the GPS) and TSE (true);
5. the kinematic fixed-speed LQR against the velocity-invariant controllers
   across speeds (section 3), offline on the same plant model.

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

from atlantis_gnc.core.lqg import ControllerDesign, load_controller
from atlantis_gnc.core.statespace import load_model
from atlantis_sim.closed_loop import UDP_MULTICAST_GROUP, back_and_forth, straight_line
from atlantis_sim.workflow import (
    ORIGIN_DEG,
    SCORE_KEYS,
    Workflow,
    closed_loop,
    design,
    identification_runs,
    identify_model,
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
    args = parser.parse_args(argv)
    out: Path = args.out
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    started = time.monotonic()
    channel = args.can_channel or (UDP_MULTICAST_GROUP if args.can_interface == "udp_multicast" else "atlantis")
    w = Workflow(out=out, params_dir=ROOT / "params", speed_factor=args.speed_factor,
                 domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")), can_interface=args.can_interface,
                 can_channel=channel, log=lambda s: print(s, flush=True))
    w.say(f"outputs in {out}; network: {os.environ.get('ATLANTIS_NETNS', 'unknown')} namespace; "
          f"CAN: {args.can_interface}:{channel}")

    bags = identification_runs(w, [1.5, 2.5, 3.5], length_m=args.pass_length_m)
    model_file = identify_model(w, bags, order=args.order or None)
    controller_file = design(w, model_file, cross_track_max_m=args.cross_track_max_m)
    model = load_model(model_file)

    trolling = closed_loop(w, "trolling", controller_file, back_and_forth(ORIGIN_DEG, length_m=300.0, passes=2),
                           duration_s=360.0, sim={"initial_north_m": 5.0, "plant.seed": 21})
    wing = closed_loop(w, "wing", controller_file, [straight_line(ORIGIN_DEG, length_m=900.0)], duration_s=330.0,
                       sim={"plant.propulsion": "wing_sail", "plant.seed": 22, "initial_north_m": 5.0})
    w.say("section 3: fixed-speed against velocity-invariant controllers across speeds (offline, same plant)")
    comparison = speed_comparison(w, load_controller(controller_file), speeds_mps=[1.0, 2.0, 4.0, 6.0, 8.0, 10.0],
                                  kinematic_cross_track_max_m=args.kinematic_cross_track_max_m)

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
        "runs": {"trolling": trolling, "wing": wing},
        "speed_comparison": comparison,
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
    for name, entry in (("trolling motor", trolling), ("wing sail", wing)):
        text.append(
            f"{name}: STE mean {entry['cross_track_mean_m']:+.3f} m, std {entry['cross_track_std_m']:.3f} m; "
            f"TSE mean {entry['true_cross_track_mean_m']:+.3f} m, std {entry['true_cross_track_std_m']:.3f} m; "
            f"speed {entry['speed_min_mps']:.1f}-{entry['speed_max_mps']:.1f} m/s; {entry['pace']}, "
            f"{entry['lockstep_timeouts']} lockstep timeouts, "
            f"{entry['warn_diagnostics_while_tracking']} WARN/STALE diagnostics and "
            f"{entry['safe_holds_while_tracking']} safe holds while tracking"
            + (f"; wind {entry['wind_min_mps']:.1f}-{entry['wind_max_mps']:.1f} m/s "
               f"({100 * entry['wind_variation']:.0f} % of its mean)" if "wind_mean_mps" in entry else "")
        )
    text.append("paper: STE mean < 0.03 m, std 0.10-0.15 m (trolling), < 0.30 m (wing); TSE < 1 m with 0.36 m sensor error")
    for label, values in comparison["cross_track_std_m"].items():
        text.append(f"{label}: STE std by speed " + ", ".join(
            f"{v:g} m/s {'unstable' if s == float('inf') else f'{s:.3f} m'}" for v, s in zip(comparison["speeds_mps"], values, strict=True)))
    text.append(f"figures in {out / 'figures'}")
    # summary.txt holds only what the runs computed: in lockstep it is the same on a busy machine as on an
    # idle one. How long it took goes beside it.
    (out / "summary.txt").write_text("\n".join(text) + "\n")
    timing = (f"total {summary['total_wall_s']:.0f} s wall; closed loops at " + ", ".join(
        f"{name} {entry['real_time_factor']:.1f}x" for name, entry in (("trolling", trolling), ("wing", wing)))
        + " real time")
    (out / "timing.txt").write_text(timing + "\n")
    for line in [*text, timing]:
        w.say(line)
    ok = all(isinstance(entry[k], float) for entry in (trolling, wing) for k in SCORE_KEYS)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
