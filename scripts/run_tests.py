#!/usr/bin/env python3
"""The test suite, run by `make test` (and `make check`, with -m "unit or node"): ruff, mypy strict, then pytest.

Runs inside the workspace environment (scripts/atlantis.py sets it up). Extra
arguments go to pytest. pytest runs on `ATLANTIS_TEST_WORKERS` pytest-xdist
workers (default 2, one per core of the reference machine; 0 runs in this
process), whole files to a worker, each worker in a network namespace of its
own (harness/pytest_plugin.py), then the tests marked `alone` in this process
with nothing beside them; an explicit -n, or -p no:xdist, wins. Exit code:
non-zero when any step fails.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TYPED = [  # mypy strict over every package (cores, nodes, glue, tools) and the harness
    "src/atlantis_ros/atlantis_ros",
    "src/atlantis_gnc/atlantis_gnc",
    "src/atlantis_can_bridge/atlantis_can_bridge",
    "src/atlantis_sim/atlantis_sim",
    "harness",
]
LINTED = ["src", "scripts", "test", "bench", "harness"]


def step(title: str, cmd: list[str]) -> int:
    print(f"==> {title}: {' '.join(cmd)}", flush=True)
    return subprocess.run(cmd, cwd=ROOT).returncode


SLOWEST_SHOWN = 15
"""The whole suite's report ends with its slowest tests (pytest --durations): where the suite's time goes."""

WORKERS_ENV = "ATLANTIS_TEST_WORKERS"
DEFAULT_WORKERS = 2


def xdist_args(argv: list[str]) -> list[str]:
    """The pytest-xdist options to add to `argv`: none when it sets its own or the workers are off."""
    if any(a == "-n" or a.startswith(("-n", "--numprocesses")) for a in argv) or "no:xdist" in argv:
        return []
    text = os.environ.get(WORKERS_ENV, str(DEFAULT_WORKERS))
    try:
        workers = int(text)
    except ValueError:
        raise SystemExit(f"{WORKERS_ENV} must be a whole number of workers (0: none), found {text!r}") from None
    if workers < 0:
        raise SystemExit(f"{WORKERS_ENV} must be 0 or more, found {workers}")
    return ["-n", str(workers), "--dist", "loadfile", "--no-loadscope-reorder"] if workers > 0 else []


def pytest_runs(argv: list[str]) -> list[list[str]]:
    """The pytest runs: with arguments, one as asked; the whole suite on workers in two, every test but those
    marked ``alone`` on the workers, then those one after the other in this process (a test that is a whole
    machine's load by itself, as a two-node Ray cluster running two graphs, runs with nothing beside it)."""
    workers = xdist_args(argv)
    if argv or not workers:
        return [[*workers, *argv]]
    return [[*workers, "-m", "not alone", f"--durations={SLOWEST_SHOWN}"], ["-p", "no:xdist", "-m", "alone"]]


def main(argv: list[str]) -> int:
    failures = []
    if step("ruff", [sys.executable, "-m", "ruff", "check", *LINTED]) != 0:
        failures.append("ruff")
    if step("mypy", [sys.executable, "-m", "mypy", *TYPED]) != 0:
        failures.append("mypy")
    for args in pytest_runs(argv):
        code = step("pytest", [sys.executable, "-m", "pytest", *args])
        if code == 5:
            print("pytest collected no tests: that is a failure here", flush=True)
        if code != 0 and "pytest" not in failures:
            failures.append("pytest")
    if failures:
        print(f"FAILED steps: {', '.join(failures)}", flush=True)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
