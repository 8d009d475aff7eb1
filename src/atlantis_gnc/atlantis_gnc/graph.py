"""Start a graph of ROS 2 node processes from Python, and stop every one of them.

No launch files: each node is its installed executable (`lib/<package>/<exe>`,
what `ros2 run` would start) in its own process group, with its parameter
file from params/, its output in a log file. Stopping sends SIGINT to each
group (the nodes send their safe commands), then SIGKILL to what is left.
Used by the demo, the boat's start script and the end-to-end tests.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

__all__ = ["NodeSpec", "NodeGraph", "node_graph", "executable_path", "GraphError"]


class GraphError(RuntimeError):
    """A node could not be found or started, or died."""


@dataclass(frozen=True)
class NodeSpec:
    """One node process: package, executable, parameter files and `-p name:=value` overrides."""

    package: str
    executable: str
    params_files: Sequence[Path] = ()
    parameters: Mapping[str, object] = field(default_factory=dict)
    name: str = ""

    @property
    def label(self) -> str:
        return self.name or self.executable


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
    """Running node processes; use :func:`node_graph` to get one that always cleans up."""

    def __init__(self, log_dir: Path, env: Mapping[str, str]) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(env)
        self.processes: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, spec: NodeSpec) -> subprocess.Popen[bytes]:
        cmd = [str(executable_path(spec.package, spec.executable)), "--ros-args"]
        for params_file in spec.params_files:
            cmd += ["--params-file", str(params_file)]
        for key, value in spec.parameters.items():
            cmd += ["-p", f"{key}:={_ros_value(value)}"]
        log = open(self.log_dir / f"{spec.label}.log", "wb")  # noqa: SIM115  (closed with the process)
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=self.env, start_new_session=True)
        log.close()
        self.processes[spec.label] = proc
        return proc

    def check_alive(self) -> None:
        """Raise GraphError naming a node that exited, with the end of its log."""
        for label, proc in self.processes.items():
            if proc.poll() is not None:
                raise GraphError(f"node {label} exited with {proc.returncode}:\n{self.log_tail(label)}")

    def log_tail(self, label: str, lines: int = 20) -> str:
        path = self.log_dir / f"{label}.log"
        text = path.read_text(errors="replace") if path.exists() else ""
        return "\n".join(text.splitlines()[-lines:])

    def stop(self, timeout_s: float = 5.0) -> dict[str, int]:
        """SIGINT every process group, wait, SIGKILL the rest; return the exit codes."""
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
                proc.wait()
        # Children the nodes may have left in their groups.
        for proc in self.processes.values():
            _signal_group(proc, signal.SIGKILL)
        return {label: int(proc.returncode) for label, proc in self.processes.items()}


def _signal_group(proc: subprocess.Popen[bytes], sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)


@contextmanager
def node_graph(log_dir: Path, env: Mapping[str, str] | None = None) -> Iterator[NodeGraph]:
    """A NodeGraph whose processes are stopped on exit, on error too."""
    graph = NodeGraph(log_dir, os.environ if env is None else env)
    try:
        yield graph
    finally:
        graph.stop()
