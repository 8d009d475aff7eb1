"""identify: bags of identification passes in, a model file out (OKID + ERA/DC, section 4).

    atlantis-identify BAG [BAG ...] -o MODEL.yaml [--report-dir DIR] [--order N] [-p 80]

Reads the passes (atlantis_gnc.core.bags), holds every `--holdout-every`-th
pass out, identifies A, B, C, D and the observer gain G from the rest on
speed-normalized outputs, validates on the held-out passes, and writes the
model file, the Hankel singular value plot (Fig. 7), the reconstructions of
the held-out passes (Fig. 8-9) and report.txt. Nothing is written when any
step fails; the exit code is then 2 and the message says why.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from atlantis_gnc.core.bags import PassOptions, read_passes
from atlantis_gnc.core.era import suggest_order
from atlantis_gnc.core.errors import AtlantisGncError
from atlantis_gnc.core.identification import PAPER_OBSERVER_ORDER, IdentificationResult, identify
from atlantis_gnc.core.normalization import Normalization, SpeedNormalization
from atlantis_gnc.core.records import IoRecord
from atlantis_gnc.core.statespace import save_model
from atlantis_gnc.core.validation import ValidationResult, validate

__all__ = ["main", "split_passes", "output_units"]

OUTPUT_NAMES = ("cross_track", "azimuth_error", "rudder_angle")


def output_units(kind: Normalization) -> tuple[str, str, str]:
    """Units of y = [Y / V^a, psi / V^b, delta]."""
    cross = {0: "m", 1: "m/(m/s)^2", 2: "m/(m/s)"}[int(kind)]
    azimuth = "rad" if kind is Normalization.NONE else "rad/(m/s)"
    return cross, azimuth, "rad"


def split_passes(records: Sequence[IoRecord], every: int) -> tuple[list[IoRecord], list[IoRecord]]:
    """(training, held out): every `every`-th pass is held out, the others train; one pass trains and validates."""
    if len(records) < 2 or every < 2:
        return list(records), list(records)
    held = [r for i, r in enumerate(records) if i % every == every - 1]
    train = [r for i, r in enumerate(records) if i % every != every - 1]
    return train, held


def _progress(name: str, fraction: float) -> None:
    print(f"\r[identify] reading passes from {name}: {100 * fraction:5.1f} %", end="" if fraction < 1 else "\n", file=sys.stderr, flush=True)


def report(result: IdentificationResult, train: Sequence[IoRecord], held: Sequence[IoRecord],
           checks: Sequence[ValidationResult], bags: Sequence[str], seconds: float) -> str:
    m = result.model
    speeds = [float(r.meta.get("mean_speed_mps", np.nan)) for r in train]
    lines = [
        "Atlantis identification report (OKID + ERA/DC)",
        f"bags: {', '.join(bags)}",
        f"passes: {len(train)} for identification ({sum(r.n_samples for r in train)} samples, "
        f"mean speeds {', '.join(f'{v:.2f}' for v in speeds)} m/s), {len(held)} held out",
        f"normalization: {m.normalization.name} (speed floor {m.speed_floor_mps:g} m/s); observer order p = {result.p}",
        f"model order: {m.n_states} (the Hankel singular values suggest {suggest_order(result.realization.hankel_singular_values)}); "
        f"observer gain from {m.provenance.get('observer_gain')}",
        "Hankel singular values: " + ", ".join(f"{v:.4g}" for v in result.hankel_singular_values[:10]),
        "poles |z|: " + ", ".join(f"{abs(z):.4f}" for z in m.poles()),
        "observer poles |z| (A + G C): " + ", ".join(f"{abs(z):.4f}" for z in m.observer_poles()),
        "held-out reconstruction (std of the error, physical units; fit %):",
    ]
    for check in checks:
        parts = [
            f"{name} open loop {ol:.4g} {unit} ({fo:.0f} %), observer {ob:.4g} {unit} ({fb:.0f} %)"
            for name, ol, ob, fo, fb, unit in zip(OUTPUT_NAMES, check.error_std_open_loop, check.error_std_observer,
                                                   check.fit_open_loop, check.fit_observer, check.physical_units, strict=True)
        ]
        lines.append(f"  {check.record_name}: " + "; ".join(parts))
    lines.append(f"took {seconds:.1f} s")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="atlantis-identify", description=__doc__.splitlines()[0])
    parser.add_argument("bags", nargs="+", help="rosbag2 bags (directories) of identification passes")
    parser.add_argument("-o", "--output", required=True, type=Path, help="model file to write (YAML)")
    parser.add_argument("--report-dir", type=Path, help="folder for the plots and report.txt (default: beside the model)")
    parser.add_argument("--order", type=int, help="model order (default: from the Hankel singular values)")
    parser.add_argument("-p", "--observer-order", type=int, default=PAPER_OBSERVER_ORDER, help="OKID observer order p (paper: 80)")
    parser.add_argument("--method", choices=["era_dc", "era"], default="era_dc")
    parser.add_argument("--normalization", choices=["exact", "paper", "none"], default="exact")
    parser.add_argument("--speed-floor-mps", type=float, default=1.0, help="lower bound of the normalizing speed (eq. 26-27)")
    parser.add_argument("--holdout-every", type=int, default=4, help="hold out every k-th pass for validation")
    parser.add_argument("--settle-s", type=float, default=5.0, help="left out at the start of each line, s")
    parser.add_argument("--min-pass-s", type=float, default=30.0, help="shortest usable pass, s")
    args = parser.parse_args(argv)
    started = time.monotonic()
    try:
        kind = Normalization[args.normalization.upper()]
        options = PassOptions(normalization=SpeedNormalization(kind, args.speed_floor_mps), settle_s=args.settle_s,
                              min_pass_s=args.min_pass_s)
        records = read_passes(args.bags, options, progress=_progress)
        train, held = split_passes(records, args.holdout_every)
        print(f"[identify] {len(records)} passes: {len(train)} to identify, {len(held)} held out", file=sys.stderr)
        result = identify(
            train, p=args.observer_order, order=args.order, method=args.method, normalization=kind,
            speed_floor_mps=args.speed_floor_mps, input_names=("rudder_rate",), input_units=("rad/s",),
            output_names=OUTPUT_NAMES, output_units=output_units(kind),
            provenance={"bags": [str(Path(b).resolve()) for b in args.bags], "held_out": [r.name for r in held],
                        "tool": "atlantis-identify"},
        )
        checks = [validate(result.model, r) for r in held]
        report_dir = args.report_dir or args.output.parent
        text = report(result, train, held, checks, args.bags, time.monotonic() - started)
        from atlantis_gnc import plots

        plots.hankel_singular_values(result.hankel_singular_values[:30], result.model.n_states,
                                     report_dir / "hankel_singular_values.png")
        for i, (record, check) in enumerate(zip(held, checks, strict=True)):
            plots.reconstruction(record, check, report_dir / f"reconstruction_{i + 1}.png", OUTPUT_NAMES, result.model)
        save_model(args.output, result.model)
        (report_dir / "report.txt").write_text(text)
    except (AtlantisGncError, OSError) as exc:
        print(f"atlantis-identify: {exc}", file=sys.stderr)
        return 2
    print(text, end="")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
