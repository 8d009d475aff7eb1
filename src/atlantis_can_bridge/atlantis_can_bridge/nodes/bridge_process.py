"""What a process that runs a CAN bridge sets for itself: the GIL switch interval (a process-wide setting).

The bridge's receive thread and its executor share the GIL: with Python's
default 5 ms switch interval a command waits up to that long behind a burst of
frames; at :data:`GIL_SWITCH_INTERVAL_S` (0.5 ms) the executor gets it within
a frame or two. A process-wide setting, so the executables' main() make it
(`can_bridge.run_bridge`, sim_with_bridge), never the node.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

__all__ = ["GIL_SWITCH_INTERVAL_S", "bridge_switch_interval"]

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
