"""The boat's namespace for rclpy nodes: every Atlantis node's topics and services are relative to it.

A node starts in ``/atlantis`` unless told otherwise, so ``ros2 run atlantis_gnc
line_guidance --ros-args -r __ns:=/boat1`` moves its topics (``/boat1/track_error``),
and ``-r __ns:=/boat1`` on every node of a graph moves a whole boat. `/clock`,
`/diagnostics`, `/rosout` and `/parameter_events` stay global, as ROS has them;
a simulator running several boats gives each its own (:func:`boat_sim_remaps`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from atlantis_gnc.core.boat_names import BOAT_NAMESPACE, NamespaceError, boat_topic, namespace_of

__all__ = ["BOAT_NAMESPACE", "NamespaceError", "boat_topic", "namespace_of", "in_boat_namespace", "boat_sim_remaps", "boat_sim_topic",
           "SIM_GLOBAL_TOPICS"]


def in_boat_namespace(node_options: Mapping[str, Any]) -> dict[str, Any]:
    """`node_options` for rclpy's Node with the namespace defaulted to :data:`BOAT_NAMESPACE` (`__ns` still wins)."""
    options = dict(node_options)
    options.setdefault("namespace", BOAT_NAMESPACE)
    return options


SIM_GLOBAL_TOPICS = ("/clock", "/diagnostics")
"""The global topics a simulated boat outside the default namespace has of its own (:func:`boat_sim_topic`)."""


def boat_sim_topic(namespace: str, name: str) -> str:
    """Where a simulated boat in `namespace` has the global topic `name` (one of :data:`SIM_GLOBAL_TOPICS`): the
    topic itself in the default namespace, elsewhere the boat's own (`/boat1/clock`): each simulated boat runs on
    its own lockstep sim time, and the diagnostics it is scored on are stamped on that time."""
    ns = namespace_of(namespace)
    return name if ns == namespace_of(BOAT_NAMESPACE) else f"{ns}{name}"


def boat_sim_remaps(namespace: str) -> list[str]:
    """The remap rules (`from:=to`) every node of a simulated boat gets (:func:`boat_sim_topic`): none in the
    default namespace. A real boat needs none (wall time)."""
    return [f"{name}:={boat_sim_topic(namespace, name)}" for name in SIM_GLOBAL_TOPICS
            if boat_sim_topic(namespace, name) != name]
