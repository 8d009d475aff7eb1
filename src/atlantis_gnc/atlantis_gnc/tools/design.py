"""design: model file in, controller file out (LQR by Bryson's rule on the outputs, eq. 29).

    atlantis-design MODEL.yaml -o CONTROLLER.yaml [--cross-track-max-m 0.1] [--design-speed-mps 2]

The cost is on cross-track only by default (psi_max = inf). For a
speed-normalized model the cross-track maximum is converted at the design
speed (EXACT: y_max / V^2); with EXACT normalization the resulting controller
is the same at every speed, which is the point of eq. (26)-(28).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from atlantis_gnc.core.errors import AtlantisGncError
from atlantis_gnc.core.lqg import ControllerKind, design_controller, save_controller
from atlantis_gnc.core.normalization import Normalization
from atlantis_gnc.core.statespace import load_model

__all__ = ["main", "normalized_cross_track_max"]


def normalized_cross_track_max(cross_track_max_m: float, design_speed_mps: float, kind: Normalization) -> float:
    """y_max in the model's cross-track units at the design speed."""
    return cross_track_max_m / max(design_speed_mps, 1e-9) ** Normalization(kind).cross_track_power


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="atlantis-design", description=__doc__.splitlines()[0])
    parser.add_argument("model", help="model file (from atlantis-identify, or any atlantis_gnc/model file)")
    parser.add_argument("-o", "--output", required=True, help="controller file to write")
    parser.add_argument("--kind", choices=["lqg", "kinematic_lqr"], default="lqg")
    parser.add_argument("--cross-track-max-m", type=float, default=0.1, help="Bryson y_max, m (default 0.1)")
    parser.add_argument("--azimuth-max-deg", type=float, default=math.inf, help="Bryson psi_max, deg (default inf)")
    parser.add_argument("--design-speed-mps", type=float, default=2.0, help="speed at which y_max is converted, m/s")
    parser.add_argument("--rudder-rate-max-deg-s", type=float, default=25.0, help="Bryson u_max and the command limit, deg/s")
    args = parser.parse_args(argv)
    try:
        model = load_model(args.model, require_observer=args.kind == "lqg")
        kind = ControllerKind[args.kind.upper()]
        y_max = normalized_cross_track_max(args.cross_track_max_m, args.design_speed_mps, model.normalization)
        psi_max = math.radians(args.azimuth_max_deg) / (
            max(args.design_speed_mps, 1e-9) ** model.normalization.azimuth_power
        )
        design = design_controller(
            model, cross_track_max=y_max, azimuth_max=psi_max, rudder_rate_max_rad_s=math.radians(args.rudder_rate_max_deg_s),
            kind=kind, provenance={"model_file": str(args.model), "cross_track_max_m": args.cross_track_max_m,
                                   "design_speed_mps": args.design_speed_mps},
        )
        save_controller(args.output, design)
    except (AtlantisGncError, OSError) as exc:
        print(f"atlantis-design: {exc}", file=sys.stderr)
        return 2
    poles = design.closed_loop_poles
    print(f"{kind.name} K = {np.round(design.k, 4).tolist()}; closed-loop |poles| {np.round(np.abs(poles), 4).tolist()}")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
