#!/usr/bin/env python3
"""Set up, build and run the Atlantis GNC workspace.

One entry point, standard library only, run with any Python >= 3.10:

    python3 scripts/atlantis.py setup      # venv + pinned packages + colcon build
    python3 scripts/atlantis.py demo       # the paper's workflow in simulation
    python3 scripts/atlantis.py test       # the whole test suite
    python3 scripts/atlantis.py check      # ruff, mypy and the unit and node tests (the edit-test loop)
    python3 scripts/atlantis.py bench      # benchmarks (print figures)
    python3 scripts/atlantis.py sweep EXPERIMENT.yaml   # a sweep (harness/sweep; docs/sweep.md)
    python3 scripts/atlantis.py run -- CMD # any command in the workspace env
    python3 scripts/atlantis.py shell      # prints the lines to source by hand

Every step is idempotent: the venv is reinstalled only when requirements.lock
changes, the workspace rebuilt only when a file under src/ or colcon.meta
changes. `demo`, `test`, `bench` and `sweep` (without --address) run in a
private network namespace with only a loopback device where one can be made
(`unshare -n` as root, `unshare -rn` otherwise), with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST always.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import NoReturn

ROOT = Path(__file__).resolve().parent.parent
VENV = Path(os.environ.get("ATLANTIS_VENV", ROOT / ".venv"))
LOCK = ROOT / "requirements.lock"
INSTALL = ROOT / "install"
STAMP_REQUIREMENTS = VENV / ".atlantis-requirements.sha256"
STAMP_BUILD = ROOT / "build" / ".atlantis-sources.sha256"
NETNS_MARK = "ATLANTIS_NETNS"
MIN_PYTHON = (3, 10)

# Prefixes that the ROS wheels' CMake export files carry from the machine they
# were built on (see shared notes: "wheel traps").
_WHEEL_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+t?")
_WHEEL_PURELIB = re.compile(r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+t?/site-packages")


def say(message: str) -> None:
    print(f"[atlantis] {message}", file=sys.stderr, flush=True)


def fail(message: str) -> NoReturn:
    say(f"error: {message}")
    raise SystemExit(2)


def digest(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(paths):
        h.update(str(path.relative_to(ROOT)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def venv_python() -> Path:
    return VENV / "bin" / "python"


# ----------------------------------------------------------------- setup


def ensure_venv() -> None:
    if sys.version_info < MIN_PYTHON:
        fail(f"Python >= {'.'.join(map(str, MIN_PYTHON))} is needed, found {sys.version.split()[0]}")
    if not venv_python().exists():
        say(f"creating the virtual environment {VENV}")
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    wanted = digest([LOCK])
    if STAMP_REQUIREMENTS.exists() and STAMP_REQUIREMENTS.read_text().strip() == wanted:
        return
    say("installing the pinned packages of requirements.lock (first time: about a minute)")
    started = time.monotonic()
    subprocess.run(
        # --no-compile: byte-compiling every installed module (Ray's and SciPy's thousands) costs more than the
        # lazy compilation of the ones a run imports
        [str(venv_python()), "-m", "pip", "install", "--disable-pip-version-check", "--no-compile", "-q", "-r",
         str(LOCK)],
        check=True,
    )
    fix_wheel_cmake_paths()
    STAMP_REQUIREMENTS.write_text(wanted + "\n")
    say(f"packages installed in {time.monotonic() - started:.0f} s")


def fix_wheel_cmake_paths() -> None:
    """Point the wheels' CMake exports at this venv's interpreter (wheel trap 1)."""
    query = (
        "import sysconfig, numpy; print(sysconfig.get_paths()['include']); "
        "print(sysconfig.get_paths()['purelib'])"
    )
    out = subprocess.run([str(venv_python()), "-c", query], check=True, capture_output=True, text=True)
    include, purelib = out.stdout.split()[-2:]
    changed = 0
    for cmake_file in (VENV / "share").glob("*/cmake/*.cmake"):
        text = cmake_file.read_text()
        fixed = _WHEEL_PURELIB.sub(purelib, _WHEEL_INCLUDE.sub(include, text))
        if fixed != text:
            cmake_file.write_text(fixed)
            changed += 1
    if changed:
        say(f"rewrote build-machine paths in {changed} CMake export files of the ROS wheels")


def venv_env() -> dict[str, str]:
    env = dict(os.environ)
    env["VIRTUAL_ENV"] = str(VENV)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONHOME", None)
    for var in ("AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        parts = [str(VENV)] + [p for p in env.get(var, "").split(os.pathsep) if p and p != str(VENV)]
        env[var] = os.pathsep.join(parts)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


def build_sources() -> list[Path]:
    files = [ROOT / "colcon.meta"]
    for path in (ROOT / "src").rglob("*"):
        skip = "__pycache__" in path.parts or "test" in path.relative_to(ROOT / "src").parts[1:2]
        if path.is_file() and not skip and not path.name.endswith(".pyc"):
            files.append(path)
    return files


def ensure_build() -> None:
    ensure_venv()
    wanted = digest(build_sources())
    if STAMP_BUILD.exists() and STAMP_BUILD.read_text().strip() == wanted and (INSTALL / "setup.bash").exists():
        link_harness_tools()
        return
    say("building the workspace with colcon")
    started = time.monotonic()
    cmd = [
        str(VENV / "bin" / "colcon"),
        "--log-base", str(ROOT / "log"),
        "build",
        "--base-paths", str(ROOT / "src"),
        "--build-base", str(ROOT / "build"),
        "--install-base", str(INSTALL),
        "--metas", str(ROOT / "colcon.meta"),
        "--symlink-install",
        "--event-handlers", "console_cohesion-", "status-", "summary+",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, env=venv_env())
    if proc.returncode != 0:
        fail(f"colcon build failed (exit {proc.returncode}); the logs are under {ROOT / 'log'}/latest_build")
    STAMP_BUILD.parent.mkdir(parents=True, exist_ok=True)
    STAMP_BUILD.write_text(wanted + "\n")
    link_tools()
    link_harness_tools()
    say(f"workspace built in {time.monotonic() - started:.0f} s")


def link_tools() -> None:
    """Put the offline tools (atlantis-identify, atlantis-design, ...) on the venv's PATH."""
    for tool in INSTALL.glob("*/lib/*/atlantis-*"):
        link = VENV / "bin" / tool.name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(tool)


HARNESS_TOOLS = {"atlantis-sweep": "sweep"}
"""Commands of the (not installed) harness/ folder: a wrapper in the venv's bin runs `scripts/atlantis.py <command>`."""


def link_harness_tools() -> None:
    """Put wrappers for the harness's commands (atlantis-sweep) on the venv's PATH; rewritten only when changed."""
    for tool, command in HARNESS_TOOLS.items():
        wrapper = VENV / "bin" / tool
        text = (f"#!/bin/sh\n# {tool}: the workspace's `{command}` command (harness/ is not installed)\n"
                f"exec {shlex.quote(sys.executable)} {shlex.quote(str(Path(__file__).resolve()))} {command} \"$@\"\n")
        if wrapper.is_symlink():
            wrapper.unlink()
        if not wrapper.exists() or wrapper.read_text() != text:
            wrapper.write_text(text)
            wrapper.chmod(0o755)


def workspace_env() -> dict[str, str]:
    """The environment of `source install/setup.bash` over the venv (call after ensure_build)."""
    base = venv_env()
    script = f"source {shlex.quote(str(INSTALL / 'setup.bash'))} >/dev/null && env -0"
    out = subprocess.run(["bash", "-c", script], env=base, check=True, capture_output=True).stdout
    env = dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(
        [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p and p != str(VENV)] + [str(VENV)]
    )
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ATLANTIS_ROOT"] = str(ROOT)
    # the harness (demo, tests, benches) is not installed: it is imported from the repository root
    env["PYTHONPATH"] = os.pathsep.join(
        [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and p != str(ROOT)] + [str(ROOT)]
    )
    return env


# ------------------------------------------------------- network namespace


def in_private_netns() -> bool:
    """True when the only network device of this process is the loopback."""
    try:
        lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    except OSError:
        return False
    devices = {line.split(":", 1)[0].strip() for line in lines}
    return devices == {"lo"}


def enter_private_netns(argv: list[str]) -> None:
    """Re-execute this script in a new network namespace with only loopback.

    Returns (without re-executing) when already inside one, or when none can be
    made; in that case the caller keeps ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    and the CAN bus stays in one process (python-can 'virtual').
    """
    if os.environ.get(NETNS_MARK) or in_private_netns():
        return
    unshare = shutil.which("unshare")
    ip = shutil.which("ip") or next((p for p in ("/usr/sbin/ip", "/sbin/ip") if Path(p).exists()), None)
    if unshare is None or ip is None:
        say("cannot make a private network namespace (unshare or ip missing): "
            "staying on this network with DDS on localhost and CAN in one process")
        os.environ[NETNS_MARK] = "none"
        return
    flags = ["-n"] if os.geteuid() == 0 else ["-r", "-n"]
    probe = subprocess.run([unshare, *flags, ip, "link", "set", "lo", "up"], capture_output=True, text=True)
    if probe.returncode != 0:
        say(f"cannot make a private network namespace ({probe.stderr.strip() or 'unshare refused'}): "
            "staying on this network with DDS on localhost and CAN in one process")
        os.environ[NETNS_MARK] = "none"
        return
    inner = (
        f"{shlex.quote(ip)} link set lo up && "
        f"{shlex.quote(ip)} route add 224.0.0.0/4 dev lo && "
        # python-can's udp_multicast port (43113) out of the ephemeral range: no port-0 socket takes it first
        "{ echo 43113 > /proc/sys/net/ipv4/ip_local_reserved_ports || true; } 2>/dev/null && "
        f"exec \"$@\""
    )
    env = dict(os.environ, **{NETNS_MARK: "private"})
    cmd = [unshare, *flags, "sh", "-c", inner, "sh", sys.executable, str(Path(__file__).resolve()), *argv]
    os.execvpe(unshare, cmd, env)


# ----------------------------------------------------------------- commands


def run_in_workspace(cmd: list[str], *, private_net: bool, argv: list[str], cwd: Path = ROOT) -> int:
    ensure_build()
    if private_net:
        enter_private_netns(argv)
    env = workspace_env()
    env.setdefault(NETNS_MARK, "private" if in_private_netns() else "none")
    if env[NETNS_MARK] == "private":
        say("running inside a private network namespace (loopback only)")
    return subprocess.run(cmd, cwd=cwd, env=env).returncode


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="atlantis", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("setup", help="create the venv, install pinned packages, build with colcon")
    sub.add_parser("demo", help="run the paper's workflow in simulation (options go to scripts/demo.py)")
    sub.add_parser("test", help="run the whole test suite (options go to pytest)")
    sub.add_parser("check", help="ruff, mypy and the unit and node tests, no node processes (options go to pytest)")
    sub.add_parser("bench", help="run the benchmarks; they print figures")
    sub.add_parser("boat", help="start the onboard graph on a real CAN interface (options go to scripts/boat.py)")
    sub.add_parser("sim", help="start a simulated boat by hand, in its namespace (options go to scripts/sim_boat.py)")
    sub.add_parser("sweep", help="run an experiment file's runs (options go to harness/sweep; docs/sweep.md)")
    sub.add_parser("run", help="run a command in the workspace environment (no namespace)")
    sub.add_parser("netns", help="run a command in the workspace environment inside the private network namespace")
    sub.add_parser("shell", help="print the lines that set up this environment in a shell")
    args, extra = parser.parse_known_args(argv)
    if extra and args.command not in ("demo", "test", "check", "bench", "boat", "sim", "sweep", "run", "netns"):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    extra = extra[1:] if extra[:1] == ["--"] else extra

    if args.command == "setup":
        ensure_build()
        say("ready")
        return 0
    if args.command == "demo":
        return run_in_workspace([str(venv_python()), str(ROOT / "scripts" / "demo.py"), *extra],
                                private_net=True, argv=argv)
    if args.command == "test":
        return run_in_workspace([str(venv_python()), str(ROOT / "scripts" / "run_tests.py"), *extra],
                                private_net=True, argv=argv)
    if args.command == "check":
        return run_in_workspace([str(venv_python()), str(ROOT / "scripts" / "run_tests.py"), "-m", "unit or node", *extra],
                                private_net=True, argv=argv)
    if args.command == "bench":
        return run_in_workspace([str(venv_python()), str(ROOT / "scripts" / "bench.py"), *extra],
                                private_net=True, argv=argv)
    if args.command == "boat":
        return run_in_workspace([str(venv_python()), str(ROOT / "scripts" / "boat.py"), *extra],
                                private_net=False, argv=argv)
    if args.command == "sim":  # the virtual bus keeps CAN in one process: DDS on loopback, seen by ros2 on this host
        return run_in_workspace([str(venv_python()), str(ROOT / "scripts" / "sim_boat.py"), *extra],
                                private_net=False, argv=argv)
    if args.command == "sweep":
        # On a cluster (--address) the driver stays on this host's network; otherwise a local Ray instance and the
        # runs stay in the private namespace (loopback only).
        on_cluster = any(a == "--address" or a.startswith("--address=") for a in extra)
        return run_in_workspace([str(venv_python()), "-m", "harness.sweep", *extra], private_net=not on_cluster,
                                argv=argv, cwd=Path.cwd())  # the user's paths are relative to where they are
    if args.command in ("run", "netns"):
        cmd = extra
        if not cmd:
            fail(f"{args.command} needs a command, e.g. scripts/atlantis.py {args.command} -- python -c 'import rclpy'")
        return run_in_workspace(cmd, private_net=args.command == "netns", argv=argv)
    if args.command == "shell":
        ensure_build()
        print(f"source {shlex.quote(str(VENV / 'bin' / 'activate'))}")
        print(f"source {shlex.quote(str(INSTALL / 'setup.bash'))}")
        print(f"export AMENT_PREFIX_PATH=\"$AMENT_PREFIX_PATH:{VENV}\"")
        print("export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST")
        print(f"export PYTHONPATH=\"$PYTHONPATH:{ROOT}\"")
        return 0
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
