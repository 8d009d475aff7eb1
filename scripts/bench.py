#!/usr/bin/env python3
"""Run the benchmarks (bench/bench_*.py); each prints its figures. Not tests: nothing is timed against a limit.

    python3 scripts/atlantis.py bench                  # all
    python3 scripts/atlantis.py bench identification   # bench/bench_identification.py
    python3 scripts/atlantis.py bench faults -- --trials 5 --soak-sim-s 600   # options after -- go to the benchmark
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "bench"


def main(argv: list[str]) -> int:
    split = next((i for i, a in enumerate(argv) if a.startswith("-")), len(argv))
    names, options = argv[:split], argv[split:]
    options = options[1:] if options[:1] == ["--"] else options
    scripts = [BENCH / f"bench_{n}.py" for n in names] if names else sorted(BENCH.glob("bench_*.py"))
    missing = [s.name for s in scripts if not s.exists()]
    if missing:
        known = ", ".join(p.stem.removeprefix("bench_") for p in sorted(BENCH.glob("bench_*.py")))
        print(f"no benchmark {', '.join(missing)}; known: {known}", file=sys.stderr)
        return 2
    failed = 0
    for script in scripts:
        print(f"==> {script.name}", flush=True)
        failed |= subprocess.run([sys.executable, str(script), *options]).returncode != 0
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
