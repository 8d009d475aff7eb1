"""The main() of every node, as in ros2/demos: spin, shut down cleanly, send the safe command."""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .params import ParameterError

__all__ = ["run_node", "run_nodes", "make_executor", "EXECUTOR_ENV", "NodeRefusal"]


class NodeRefusal(RuntimeError):
    """Raised from a node's callback when it cannot go on (its message says why and what to do):
    :func:`run_nodes` prints it as one error line, cleans up as on Ctrl-C, and exits 2."""

    def __init__(self, node_name: str, message: str) -> None:
        super().__init__(message)
        self.node_name = node_name

EXECUTOR_ENV = "ATLANTIS_EXECUTOR"
"""`events` (default) or `single`: the executor every node process spins."""


def make_executor() -> Executor:
    """rclpy's EventsExecutor (its callbacks cost a third of SingleThreadedExecutor's,
    measured here), or SingleThreadedExecutor when ATLANTIS_EXECUTOR=single."""
    kind = os.environ.get(EXECUTOR_ENV, "events")
    if kind == "single":
        return SingleThreadedExecutor()
    if kind != "events":
        raise ValueError(f"{EXECUTOR_ENV} must be 'events' or 'single'; found {kind!r}")
    return EventsExecutor()

_SPIN_TIMEOUT_S = 0.1


def _who(exc: BaseException) -> str:
    """The node a start-up error belongs to: the node's (remapped) name, else the program's."""
    if isinstance(exc, (ParameterError, NodeRefusal)):
        return exc.node_name
    program = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    return program.removesuffix(".py") or "atlantis"


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Run the one node `factory` builds; see :func:`run_nodes`."""
    return run_nodes([factory], args)


def run_nodes(factories: Sequence[Callable[[], Node]], args: Sequence[str] | None = None) -> int:
    """Init rclpy, build the nodes (one process, one executor), spin until Ctrl-C or shutdown, clean up.

    A node may define ``on_shutdown()`` (an actuator-facing node sends its safe
    command there); it runs before the node is destroyed. A failure while
    building the node (a bad parameter or file), or a :class:`NodeRefusal`
    raised from a callback, is printed as one line and exits 2.
    """
    # rclpy's own SIGINT handler would shut the context down before the safe
    # command could go out, and an exception raised from a signal handler can
    # land inside rclpy's C++ message conversion; a flag checked between
    # bounded waits stops the loop cleanly instead.
    rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.set())
    nodes: list[Node] = []
    code = 0
    try:
        try:
            for factory in factories:
                nodes.append(factory())
        except (ValueError, OSError, ParameterException) as exc:  # a bad parameter or file: one clean line
            print(f"{_who(exc)}: error: {_one_line(exc)}", file=sys.stderr, flush=True)
            return 2
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        # A bounded wait returns to Python often enough for the flag to be seen
        # even when no message arrives (rclpy.spin would block in C).
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeRefusal as exc:
        print(f"{_who(exc)}: error: {_one_line(exc)}", file=sys.stderr, flush=True)
        code = 2
    finally:
        for node in reversed(nodes):
            hook = getattr(node, "on_shutdown", None)
            if callable(hook) and rclpy.ok():
                hook()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
