"""Workspace-level test harness: real rclpy nodes, real processes, real DDS.

- `ros_context`: an rclpy Context on a fresh ROS_DOMAIN_ID, shut down after the test.
- `e2e_env`: for tests that start node processes; fails (never skips) unless
  the run is inside a private network namespace with only loopback, as
  `make test` arranges.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PARAMS = ROOT / "params"
_domains = itertools.count(1 + os.getpid() % 40)


def _only_loopback() -> bool:
    lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    return {line.split(":", 1)[0].strip() for line in lines} == {"lo"}


@pytest.fixture(scope="session", autouse=True)
def ros_pieces() -> None:
    """Fail loudly when the ROS pieces the tests need are missing."""
    try:
        import rclpy  # noqa: F401

        import atlantis_msgs.msg  # noqa: F401
    except ImportError as exc:
        pytest.fail(f"ROS pieces missing ({exc}); run the tests with `make test`", pytrace=False)
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        pytest.fail("ROS_AUTOMATIC_DISCOVERY_RANGE must be LOCALHOST; run the tests with `make test`", pytrace=False)


@pytest.fixture
def domain_id(monkeypatch: pytest.MonkeyPatch) -> int:
    value = 1 + next(_domains) % 100
    monkeypatch.setenv("ROS_DOMAIN_ID", str(value))
    return value


@pytest.fixture
def ros_context(domain_id: int) -> Iterator[object]:
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def e2e_env(domain_id: int) -> dict[str, str]:
    if not _only_loopback():
        pytest.fail(
            "end-to-end tests start node processes and must run in a private network namespace with only "
            "loopback; run them with `make test` (scripts/atlantis.py test)", pytrace=False,
        )
    return {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
