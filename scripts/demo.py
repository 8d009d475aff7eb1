#!/usr/bin/env python3
"""The Atlantis demo in simulation, run by `make demo`.

Today: the closed loop of the kinematic, speed-normalized LQR (eq. 22-29)
across real node processes (plant_sim, line_guidance, lqg_controller) over
DDS, scored as the paper scores it (STE from the GPS, TSE from the true
state). It grows into the paper's whole workflow (identification passes
recorded to bags, OKID/ERA-DC, LQG design, trolling motor and wing sail).

Outputs go to out/demo/ (or --out): model and controller files, node logs,
summary.json and summary.txt.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from atlantis_gnc.core.kinematic import discretize, normalized_kinematic_model
from atlantis_gnc.core.statespace import save_model
from atlantis_gnc.tools import design
from atlantis_sim.closed_loop import run_closed_loop, straight_line

ROOT = Path(__file__).resolve().parent.parent
ORIGIN_DEG = (36.8, -121.8)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "demo")
    parser.add_argument("--duration-s", type=float, default=240.0, help="sim time of the closed-loop run, s")
    parser.add_argument("--speed-factor", type=float, default=10.0, help="sim seconds per wall second")
    args = parser.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    print(f"[demo] outputs in {out}; network: {os.environ.get('ATLANTIS_NETNS', 'unknown')} namespace", flush=True)

    model = discretize(normalized_kinematic_model()).replace(
        provenance={"source": "kinematic model, eq. (28), discretized at 0.2 s"}
    )
    model_file = save_model(out / "model_kinematic.yaml", model)
    controller_file = out / "controller_kinematic.yaml"
    # y_max = 0.6 m: the paper's 0.1 m kinematic design limit-cycles against the
    # plant's yaw lag, which the kinematic model does not have (section 3).
    if design.main([str(model_file), "-o", str(controller_file), "--kind", "kinematic_lqr",
                    "--cross-track-max-m", "0.6"]) != 0:
        return 2

    line = straight_line(ORIGIN_DEG, length_m=2.0 * args.duration_s + 200.0)
    print(f"[demo] closed loop, trolling motor, {args.duration_s:.0f} s sim at {args.speed_factor:g}x, "
          "starting 5 m off the line", flush=True)
    run = run_closed_loop(
        params_dir=ROOT / "params", log_dir=out / "logs" / "trolling", controller_file=controller_file,
        lines=[line], duration_s=args.duration_s, settle_s=40.0,
        sim_overrides={"speed_factor": args.speed_factor, "initial_north_m": 5.0, "seed": 1},
    )
    s = run.score
    summary = {
        "model_order": model.n_states,
        "model": "kinematic (eq. 28); identification from bags comes with issue 6",
        "runs": {"trolling": {**s.as_dict(), "wall_s": run.wall_s, "sim_s": run.sim_s,
                               "real_time_factor": run.sim_s / max(run.wall_s, 1e-9)}},
        "paper": {"trolling_cross_track_std_m": [0.10, 0.15], "navigation_sensor_error_m": 0.36},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    lines = [
        "Atlantis GNC demo (simulation)",
        f"trolling motor: STE mean {s.cross_track_mean_m:+.3f} m, std {s.cross_track_std_m:.3f} m "
        f"({s.samples} samples); TSE mean {s.true_cross_track_mean_m:+.3f} m, std {s.true_cross_track_std_m:.3f} m",
        f"closed loop {run.sim_s:.0f} s sim in {run.wall_s:.0f} s wall ({run.sim_s / run.wall_s:.1f}x real time)",
        f"node exit codes: {run.exit_codes}",
        f"total {time.monotonic() - started:.0f} s",
    ]
    (out / "summary.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(f"[demo] {line}" for line in lines), flush=True)
    return 0 if math.isfinite(s.cross_track_std_m) else 1


if __name__ == "__main__":
    sys.exit(main())
