"""A process that runs a CAN bridge: its GIL switch interval, and its exit status when the receive thread died.

The bridge's receive thread and its executor share the GIL: with Python's
default 5 ms switch interval a command waits up to that long behind a burst of
frames; at :data:`GIL_SWITCH_INTERVAL_S` (0.5 ms) the executor gets it within
a frame or two. A process-wide setting, so the executables' main() make it
(:func:`run_bridge`, sim_with_bridge), never the node. :func:`run_bridge`
runs one bridge node and exits 1 when its receive thread died (the node
stops the process itself, sending its safe commands on the way out).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING

from atlantis_ros.spin import run_node

if TYPE_CHECKING:
    from .can_bridge import CanBridgeNode

__all__ = ["GIL_SWITCH_INTERVAL_S", "bridge_switch_interval", "run_bridge"]

GIL_SWITCH_INTERVAL_S = 0.0005
"""The GIL switch interval of a bridge process, s (:func:`bridge_switch_interval`)."""


@contextlib.contextmanager
def bridge_switch_interval() -> Iterator[None]:
    """The process's GIL switch interval at the bridge's (`sys.setswitchinterval`) while in the block, then restored."""
    previous = sys.getswitchinterval()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    try:
        yield
    finally:
        sys.setswitchinterval(previous)


def run_bridge(node_class: type[CanBridgeNode], args: list[str] | None = None) -> int:
    """Run one bridge of `node_class` (can_bridge, or the test executable's subclass): run_node's exit code, or 1 when
    its receive thread died."""
    made: list[CanBridgeNode] = []

    def factory() -> CanBridgeNode:
        node = node_class(on_fatal=lambda: os.kill(os.getpid(), signal.SIGTERM))  # run_node's clean stop
        made.append(node)
        return node

    with bridge_switch_interval():
        code = run_node(factory, args)
    if code == 0 and made and made[0].fatal:
        print(f"error: {made[0].fatal}", file=sys.stderr, flush=True)
        return 1
    return code
