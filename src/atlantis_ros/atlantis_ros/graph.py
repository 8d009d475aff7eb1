"""Start a graph of ROS 2 node processes from Python, and stop every one of them.

No launch files: each node is its installed executable (`lib/<package>/<exe>`,
what `ros2 run` would start) in its own process group, with its parameter
file from params/, its output in a log file. Stopping sends SIGINT to each
group (the nodes send their safe commands), then SIGKILL to what is left.
Used by the demo, the boat's start script and the end-to-end tests.

Every node dies with the process that started it: it gets SIGTERM (it then
sends its safe command and stops) when that process ends, however it ends
(SIGKILL included), through the parent-death signal of Linux (`setpriv
--pdeathsig`, util-linux). The signal follows the thread that started the
node, so start and supervise a graph from one long-lived thread (the main
one). Where `setpriv` is missing the nodes are started without it, said
once on stderr.

Supervision: each node has a restart policy (`atlantis_ros.supervision`;
by default the graph's, which is NEVER unless given). :meth:`NodeGraph.supervise`,
called often by the script that runs the graph, restarts a node that died after
its back-off delay, logs each death and restart (exit code or signal, the
restart count) to `graph.log` in the log directory and to stderr, and raises
GraphError when a required node's policy gives up. A restarted node appends
to its log file.
"""

from __future__ import annotations

import contextlib
import enum
import functools
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from atlantis_ros.supervision import NEVER, RestartPolicy, RestartTracker, describe_exit

__all__ = ["NodeSpec", "NodeGraph", "node_graph", "executable_path", "GraphError", "GraphEvent", "EventKind",
           "RestartPolicy", "NEVER"]


STOP_WAIT_S = 10.0
"""How long the nodes get after SIGINT to send their safe commands and tear down their DDS participants, s (a
second or two on a busy 2-core machine; more only when starved)."""
SUPERVISE_PERIOD_S = 0.05
"""How often :meth:`NodeGraph.supervise_until_stopped` checks the processes, s: a death is seen within this, well
inside the bridge's 0.4 s failsafe budget."""


class GraphError(RuntimeError):
    """A node could not be found or started, or died."""


@dataclass(frozen=True)
class NodeSpec:
    """One node process: package, executable, parameter files, `-p name:=value` overrides, and where it runs:
    `namespace` (`-r __ns:=`; empty: the node's own default, /atlantis) and remap rules (`-r from:=to`).
    `name` labels the process (its log file, its restart count); default the executable."""

    package: str
    executable: str
    params_files: Sequence[Path] = ()
    parameters: Mapping[str, object] = field(default_factory=dict)
    name: str = ""
    namespace: str = ""
    remaps: Sequence[str] = ()

    @property
    def label(self) -> str:
        return self.name or self.executable


class EventKind(str, enum.Enum):
    DIED = "died"
    RESTARTED = "restarted"
    GAVE_UP = "gave_up"


@dataclass(frozen=True)
class GraphEvent:
    """A death, restart or give-up of one node, at `time_s` (time.monotonic(), s)."""

    time_s: float
    label: str
    kind: EventKind
    exit_code: int | None
    restarts: int
    message: str


def executable_path(package: str, executable: str) -> Path:
    """`<prefix>/lib/<package>/<executable>` from the ament index, as `ros2 run` finds it."""
    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError as exc:
        raise GraphError(
            f"package {package!r} is not in the ament index (AMENT_PREFIX_PATH); build the workspace "
            "and run through scripts/atlantis.py"
        ) from exc
    path = prefix / "lib" / package / executable
    if not os.access(path, os.X_OK):
        raise GraphError(f"{package} has no executable {executable!r} at {path}")
    return path


def _ros_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_ros_value(v) for v in value) + "]"
    return str(value)


class NodeGraph:
    """Running node processes; use :func:`node_graph` to get one that always cleans up.

    `policy` is the restart policy of a node started without its own (default NEVER: a death is an error).
    """

    def __init__(self, log_dir: Path, env: Mapping[str, str], policy: RestartPolicy = NEVER) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(env)
        self.policy = policy
        self.processes: dict[str, subprocess.Popen[bytes]] = {}
        self.specs: dict[str, NodeSpec] = {}
        self.trackers: dict[str, RestartTracker] = {}
        self.events: list[GraphEvent] = []
        self.pending: dict[str, float] = {}  # label -> when (monotonic s) its restart is due
        self.abandoned: set[str] = set()  # optional nodes whose policy gave up: left dead

    def start(self, spec: NodeSpec, policy: RestartPolicy | None = None) -> subprocess.Popen[bytes]:
        """Start `spec`'s process, supervised by `policy` (default: the graph's)."""
        self.specs[spec.label] = spec
        self.trackers[spec.label] = RestartTracker(policy or self.policy)
        return self._launch(spec, append=False)

    def _launch(self, spec: NodeSpec, *, append: bool) -> subprocess.Popen[bytes]:
        cmd = [str(executable_path(spec.package, spec.executable)), "--ros-args"]
        for params_file in spec.params_files:
            cmd += ["--params-file", str(params_file)]
        for key, value in spec.parameters.items():
            cmd += ["-p", f"{key}:={_ros_value(value)}"]
        if spec.namespace:
            cmd += ["-r", f"__ns:={spec.namespace}"]
        for rule in spec.remaps:
            cmd += ["-r", rule]
        log = open(self.log_dir / f"{spec.label}.log", "ab" if append else "wb")  # noqa: SIM115  (closed with the process)
        proc = subprocess.Popen([*_dies_with_parent(), *cmd], stdout=log, stderr=subprocess.STDOUT, env=self.env,
                                start_new_session=True)
        log.close()
        self.processes[spec.label] = proc
        self._log_line(f"started {spec.label} (pid {proc.pid})")
        return proc

    @property
    def restart_counts(self) -> dict[str, int]:
        """Restarts per node so far (every node started, 0 for those never restarted)."""
        return {label: tracker.restarts_total for label, tracker in self.trackers.items()}

    def kill(self, label: str, sig: int = signal.SIGKILL) -> int:
        """Send `sig` to node `label`'s process group (a fault for tests and benchmarks); returns its pid."""
        proc = self.processes[label]
        _signal_group(proc, sig)
        return proc.pid

    def supervise(self, now_s: float | None = None) -> list[GraphEvent]:
        """Restart the nodes that died (after their back-off), per their policies; return what happened.

        Raises GraphError, with the end of the node's log, when a required node's policy gives up.
        """
        now = time.monotonic() if now_s is None else now_s
        happened: list[GraphEvent] = []
        for label, proc in list(self.processes.items()):
            if label in self.abandoned:
                continue
            tracker = self.trackers[label]
            if label not in self.pending and proc.poll() is not None:
                code = int(proc.returncode)
                decision = tracker.on_death(now, code)
                if not decision.restart:
                    event = self._record(GraphEvent(
                        now, label, EventKind.GAVE_UP, code, tracker.restarts_total,
                        f"{label} (pid {proc.pid}) died with {describe_exit(code)}; not restarted: {decision.reason} "
                        f"({tracker.restarts_total} restarts so far)"))
                    happened.append(event)
                    if tracker.policy.required:
                        raise GraphError(f"{event.message}\n{self.log_tail(label)}")
                    self.abandoned.add(label)
                    continue
                happened.append(self._record(GraphEvent(
                    now, label, EventKind.DIED, code, decision.restarts_total,
                    f"{label} (pid {proc.pid}) died with {describe_exit(code)}; restart {decision.restarts_total} in "
                    f"{decision.delay_s:.2f} s ({decision.deaths_in_window} deaths within {tracker.policy.window_s:g} s)")))
                self.pending[label] = now + decision.delay_s
            if label in self.pending and now >= self.pending[label]:
                del self.pending[label]
                _signal_group(proc, signal.SIGKILL)  # anything the dead node left in its group
                new = self._launch(self.specs[label], append=True)
                happened.append(self._record(GraphEvent(
                    now, label, EventKind.RESTARTED, None, tracker.restarts_total,
                    f"{label} restarted (restart {tracker.restarts_total}, pid {new.pid})")))
        return happened

    def supervise_until_stopped(self, *, duration_s: float = 0.0, period_s: float = SUPERVISE_PERIOD_S) -> None:
        """Supervise every `period_s` until SIGINT or SIGTERM (the handlers are this call's; the previous ones are
        restored) or, with `duration_s` > 0, that much wall time; GraphError as :meth:`supervise` raises it."""
        stop = threading.Event()
        previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
        started = time.monotonic()
        try:
            while not stop.is_set() and not (duration_s > 0 and time.monotonic() - started > duration_s):
                self.supervise()
                stop.wait(period_s)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def _record(self, event: GraphEvent) -> GraphEvent:
        self.events.append(event)
        self._log_line(f"{event.kind.value} {event.message}")
        print(f"[graph] {event.message}", file=sys.stderr, flush=True)
        return event

    def _log_line(self, text: str) -> None:
        """One line of `graph.log` (every start, death and restart, with its pid), UTC-stamped."""
        stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        with open(self.log_dir / "graph.log", "a") as log:
            log.write(f"{stamp} {text}\n")

    def check_alive(self) -> None:
        """Raise GraphError naming a node that exited, with the end of its log (no restart: see supervise)."""
        for label, proc in self.processes.items():
            if label not in self.abandoned and proc.poll() is not None:
                raise GraphError(f"node {label} exited with {proc.returncode}:\n{self.log_tail(label)}")

    def log_tail(self, label: str, lines: int = 20) -> str:
        path = self.log_dir / f"{label}.log"
        text = path.read_text(errors="replace") if path.exists() else ""
        return "\n".join(text.splitlines()[-lines:])

    def stop(self, timeout_s: float = STOP_WAIT_S) -> dict[str, int]:
        """SIGINT every process group, wait up to `timeout_s` for all of them, SIGKILL the rest; return the exit
        codes (no restart from here on)."""
        self.pending.clear()
        for proc in self.processes.values():
            if proc.poll() is None:
                _signal_group(proc, signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for proc in self.processes.values():
            remaining = max(0.0, deadline - time.monotonic())
            try:
                proc.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                _signal_group(proc, signal.SIGKILL)
                try:
                    proc.wait(timeout=KILL_WAIT_S)
                except subprocess.TimeoutExpired as exc:  # in uninterruptible sleep: nothing more can be done
                    raise GraphError(f"a node (pid {proc.pid}) did not exit {KILL_WAIT_S:g} s after SIGKILL") from exc
        # Children the nodes may have left in their groups.
        for proc in self.processes.values():
            _signal_group(proc, signal.SIGKILL)
        return {label: int(proc.returncode) for label, proc in self.processes.items()}


KILL_WAIT_S = 5.0
"""How long a node killed by SIGKILL may take to be reaped, s (more means the kernel cannot end it)."""


@functools.cache
def _dies_with_parent() -> tuple[str, ...]:
    """The command prefix that gives a node SIGTERM when its parent dies (empty where setpriv is missing)."""
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        print("[graph] setpriv (util-linux) not found: node processes will not die with the process that started "
              "them", file=sys.stderr, flush=True)
        return ()
    return (setpriv, "--pdeathsig", "TERM", "--")


def _signal_group(proc: subprocess.Popen[bytes], sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)


@contextmanager
def node_graph(log_dir: Path, env: Mapping[str, str] | None = None, policy: RestartPolicy = NEVER) -> Iterator[NodeGraph]:
    """A NodeGraph (restart `policy` for nodes started without their own) stopped on exit, on error too."""
    graph = NodeGraph(log_dir, os.environ if env is None else env, policy)
    try:
        yield graph
    finally:
        graph.stop()
