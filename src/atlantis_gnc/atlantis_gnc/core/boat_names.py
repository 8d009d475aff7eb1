"""Names of a boat's topics: the namespace every Atlantis node starts in, and how a relative name resolves in it.

Pure string rules (no rclpy), shared by the nodes (`atlantis_gnc.ros.names`),
the simulator, and the bag readers: a bag holds fully qualified names
(`/boat1/track_error`), the tools ask for the boat's relative ones.
"""

from __future__ import annotations

from collections.abc import Iterable

from .errors import NamespaceError

__all__ = ["BOAT_NAMESPACE", "NamespaceError", "namespace_of", "boat_topic", "namespaces_with"]

BOAT_NAMESPACE = "atlantis"
"""The default namespace of every Atlantis node: one boat, and the paper's topic names (`/atlantis/...`)."""


def namespace_of(name: str) -> str:
    """`name` as an absolute ROS namespace: 'boat1' and '/boat1/' give '/boat1', '' and '/' the root '/'.
    Raises NamespaceError."""
    if not name.strip("/") and len(name) <= 1:
        return "/"
    parts = name.strip("/").split("/")
    if not name.strip("/") or any(not p or p[0].isdigit() or not all(c.isalnum() or c == "_" for c in p)
                                  for p in parts):
        raise NamespaceError(f"a boat namespace is names of letters, digits and '_' (not leading with a digit) "
                             f"between '/'; found {name!r}")
    return "/" + "/".join(parts)


def boat_topic(namespace: str, name: str) -> str:
    """The fully qualified name of `name` in the boat's `namespace`: ('boat1', 'gps/fix') -> '/boat1/gps/fix'.
    An absolute `name` ('/diagnostics') is returned as it is."""
    if name.startswith("/"):
        return name
    return f"{namespace_of(namespace).rstrip('/')}/{name}"


def namespaces_with(relative_name: str, topics: Iterable[str]) -> list[str]:
    """The namespaces in which `relative_name` is among the fully qualified `topics`, sorted:
    ('track_error', ['/boat1/track_error', '/b2/track_error', '/x']) -> ['/b2', '/boat1']."""
    suffix = "/" + relative_name.strip("/")
    return sorted({t[: -len(suffix)] or "/" for t in topics if t.endswith(suffix)})
