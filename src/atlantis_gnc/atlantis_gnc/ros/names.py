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

__all__ = ["BOAT_NAMESPACE", "NamespaceError", "boat_topic", "namespace_of", "in_boat_namespace", "boat_sim_remaps"]


def in_boat_namespace(node_options: Mapping[str, Any]) -> dict[str, Any]:
    """`node_options` for rclpy's Node with the namespace defaulted to :data:`BOAT_NAMESPACE` (`__ns` still wins)."""
    options = dict(node_options)
    options.setdefault("namespace", BOAT_NAMESPACE)
    return options


def boat_sim_remaps(namespace: str) -> list[str]:
    """The remap rules (`from:=to`) every node of a simulated boat gets: none in the default namespace; elsewhere
    its own /clock and /diagnostics (`/boat1/clock`): each simulated boat runs on its own lockstep sim time, and the
    diagnostics it is scored on are stamped on that time. A real boat needs none (wall time)."""
    ns = namespace_of(namespace)
    if ns == "/" + BOAT_NAMESPACE:
        return []
    return [f"/clock:={ns}/clock", f"/diagnostics:={ns}/diagnostics"]
