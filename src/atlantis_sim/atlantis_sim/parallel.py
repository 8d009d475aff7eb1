"""Several simulated runs at once, each in a network namespace of its own.

A lockstep run is a chain (plant -> bridge -> guidance -> controller -> bridge
-> plant) that keeps about one core of this 2-core machine busy; two runs side
by side use the other. They must not hear each other: python-can's
udp_multicast binds every bus to the same UDP port, and Linux delivers a
multicast datagram to every socket on that port that any socket of the host
joined the group for (IP_MULTICAST_ALL), so two buses on two groups would
still mix. Each worker process therefore enters a network namespace of its
own (loopback only, multicast routed to it) before it starts any node, as
`scripts/atlantis.py netns` does for the whole demo. Lockstep makes the
results independent of what runs beside them (the determinism test holds that
on a busy machine); only wall-clock figures change.

Where a namespace cannot be made (not root, no `ip`), the runs go one after
the other in this process.

When a run fails, the pool is terminated (SIGTERM to each worker); a worker
then unwinds as on any error, stopping its node processes, which have
sessions of their own and would otherwise go on running (seen: a plant and
its GNC chain busy for half an hour after a failed demo).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import shutil
import signal
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from atlantis_sim.closed_loop import ClosedLoopRun, SimRun, run_sim

__all__ = ["SimJob", "run_jobs", "can_isolate"]

CLONE_NEWNET = 0x40000000
DOMAIN_SPACING = 40
"""Worker k numbers its runs' DDS domains from base + k * DOMAIN_SPACING (namespaces isolate them anyway)."""


@dataclass(frozen=True)
class SimJob:
    """One run: what to run and where its node logs go."""

    run: SimRun
    log_dir: Path


def can_isolate() -> bool:
    """True when this process may make network namespaces (root, `ip` present) and is in a private one."""
    return os.environ.get("ATLANTIS_NETNS") == "private" and os.geteuid() == 0 and shutil.which("ip") is not None


def _unwind(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)  # through run_sim's clean-up: its node processes are stopped


def _enter_private_namespace(worker_domains: multiprocessing.Queue) -> None:  # type: ignore[type-arg]
    signal.signal(signal.SIGTERM, _unwind)
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(CLONE_NEWNET) != 0:
        raise OSError(ctypes.get_errno(), "unshare(CLONE_NEWNET) failed: cannot isolate a parallel run")
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    subprocess.run(["ip", "route", "add", "224.0.0.0/4", "dev", "lo"], check=True)
    os.environ["ROS_DOMAIN_ID"] = str(worker_domains.get())


def _run(job: SimJob, params_dir: Path) -> ClosedLoopRun:
    return run_sim(job.run, params_dir=params_dir, log_dir=job.log_dir,
                   domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))


def run_jobs(jobs: Sequence[SimJob], *, params_dir: Path, domain_id: int, processes: int = 2) -> list[ClosedLoopRun]:
    """Run `jobs`, up to `processes` at a time, each worker in its own network namespace; results in job order.

    With `processes` 1, or where namespaces cannot be made, one after the
    other in this process. A failing run raises its error here.
    """
    if processes <= 1 or len(jobs) <= 1 or not can_isolate():
        return [run_sim(j.run, params_dir=params_dir, log_dir=j.log_dir, domain_id=domain_id) for j in jobs]
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: no DDS threads inherited
    workers = min(processes, len(jobs))
    domains = ctx.Queue()
    for k in range(workers):
        domains.put(1 + (max(domain_id, 1) - 1 + k * DOMAIN_SPACING) % 100)
    with ctx.Pool(workers, initializer=_enter_private_namespace, initargs=(domains,), maxtasksperchild=None) as pool:
        pending = [pool.apply_async(_run, (job, params_dir)) for job in jobs]
        return [p.get() for p in pending]
