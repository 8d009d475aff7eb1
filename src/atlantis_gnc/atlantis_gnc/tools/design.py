"""design: model file in, controller file out (LQR by Bryson's rule on the outputs, eq. 29).

    atlantis-design MODEL.yaml -o CONTROLLER.yaml [--cross-track-max-m 0.1] [--design-speed-mps 2]
                    [--family-dir DIR]

With --family-dir it also designs the family over y_max from 0.01 to 1 m,
writes family.txt (K and closed-loop poles per y_max) and the pole-zero plot
of Fig. 10 (closed-loop poles of the family, zeros of the plant from the
rudder-rate command to the cross-track).

The cost is on cross-track only by default (psi_max = inf). For a
speed-normalized model the cross-track maximum is converted at the design
speed (EXACT: y_max / V^2); with EXACT normalization the resulting controller
is the same at every speed, which is the point of eq. (26)-(28).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import scipy.signal

from atlantis_gnc.core.errors import AtlantisGncError
from atlantis_gnc.core.lqg import ControllerDesign, ControllerKind, design_controller, save_controller
from atlantis_gnc.core.normalization import Normalization
from atlantis_gnc.core.statespace import StateSpaceModel, load_model

__all__ = ["main", "normalized_cross_track_max", "FAMILY_CROSS_TRACK_MAX_M", "design_family", "plant_zeros"]

FAMILY_CROSS_TRACK_MAX_M = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
"""The y_max of the design family, m (Fig. 10)."""


def normalized_cross_track_max(cross_track_max_m: float, design_speed_mps: float, kind: Normalization) -> float:
    """y_max in the model's cross-track units at the design speed."""
    return cross_track_max_m / max(design_speed_mps, 1e-9) ** Normalization(kind).cross_track_power


def design_family(model: StateSpaceModel, *, kind: ControllerKind, design_speed_mps: float, rudder_rate_max_rad_s: float,
                  cross_track_max_m: tuple[float, ...] = FAMILY_CROSS_TRACK_MAX_M) -> list[tuple[float, ControllerDesign]]:
    """(y_max m, design) for each y_max of the family."""
    return [
        (y_max, design_controller(
            model, cross_track_max=normalized_cross_track_max(y_max, design_speed_mps, model.normalization),
            rudder_rate_max_rad_s=rudder_rate_max_rad_s, kind=kind))
        for y_max in cross_track_max_m
    ]


def plant_zeros(model: StateSpaceModel) -> np.ndarray:
    """Transmission zeros from the input to the first output (cross-track)."""
    num, _ = scipy.signal.ss2tf(model.a, model.b, model.c[:1], model.d[:1])
    coefficients = np.trim_zeros(np.real_if_close(num[0]), "f")
    return np.roots(coefficients) if coefficients.size > 1 else np.zeros(0)


def write_family(out_dir: Path, model: StateSpaceModel, family: list[tuple[float, ControllerDesign]]) -> None:
    from atlantis_gnc import plots

    out_dir.mkdir(parents=True, exist_ok=True)
    lines = ["y_max_m  K  |closed-loop poles|"]
    for y_max, d in family:
        lines.append(f"{y_max:6.2f}  {np.round(d.k, 4).tolist()}  {np.round(np.sort(np.abs(d.closed_loop_poles)), 4).tolist()}")
    (out_dir / "family.txt").write_text("\n".join(lines) + "\n")
    plots.pole_zero({f"y_max {y:g} m": d.closed_loop_poles for y, d in family}, plant_zeros(model),
                    out_dir / "pole_zero.png", "closed-loop poles over y_max (Fig. 10)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="atlantis-design", description=__doc__.splitlines()[0])
    parser.add_argument("model", help="model file (from atlantis-identify, or any atlantis_gnc/model file)")
    parser.add_argument("-o", "--output", required=True, help="controller file to write")
    parser.add_argument("--kind", choices=["lqg", "kinematic_lqr"], default="lqg")
    parser.add_argument("--cross-track-max-m", type=float, default=0.1, help="Bryson y_max, m (default 0.1)")
    parser.add_argument("--azimuth-max-deg", type=float, default=math.inf, help="Bryson psi_max, deg (default inf)")
    parser.add_argument("--design-speed-mps", type=float, default=2.0, help="speed at which y_max is converted, m/s")
    parser.add_argument("--rudder-rate-max-deg-s", type=float, default=25.0, help="Bryson u_max and the command limit, deg/s")
    parser.add_argument("--family-dir", type=Path, help="also write the y_max family (family.txt, pole_zero.png) here")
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
        if args.family_dir is not None:
            family = design_family(model, kind=kind, design_speed_mps=args.design_speed_mps,
                                   rudder_rate_max_rad_s=math.radians(args.rudder_rate_max_deg_s))
            write_family(args.family_dir, model, family)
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
