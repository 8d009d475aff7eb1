"""The ROS 2 interfaces of a node, read from the node itself: topics, services, parameters, QoS, as Markdown.

Each node is started in-process on a context of its own; its topics and
services come from the ROS graph (`get_*_names_and_types_by_node`, the
resolved names), their QoS from the node's own publishers and subscriptions
(what the code asked for: DDS does not carry the history depth), and its
parameters from its descriptors (type, range, read-only, the description with
the unit) and the module's ParameterSpec defaults. `docs/ros_interfaces.md`
is written from this by `scripts/ros_interfaces.py`; a test regenerates it and
compares, so it cannot go stale.
"""

from __future__ import annotations

import array
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile

from .params import ParameterSpec

__all__ = ["NodeEntry", "NodeInterfaces", "Endpoint", "ParameterRow", "describe_node", "render_markdown"]

STANDARD_TOPICS = {"/parameter_events", "/rosout"}
STANDARD_SERVICE_SUFFIXES = ("/describe_parameters", "/get_parameter_types", "/get_parameters", "/list_parameters",
                             "/set_parameters", "/set_parameters_atomically", "/get_type_description")


@dataclass(frozen=True)
class NodeEntry:
    """How to start one node for the table: `factory(context, overrides)` builds it; `overrides` are what it needs to
    start here (a file, a virtual bus) and are not shown (the table gives the code's defaults)."""

    package: str
    executable: str
    factory: Callable[..., Node]
    specs: Sequence[ParameterSpec]
    overrides: dict[str, Any] = field(default_factory=dict)
    note: str = ""


@dataclass(frozen=True)
class Endpoint:
    name: str
    type: str
    direction: str  # "pub", "sub" or "service"
    qos: str = ""


@dataclass(frozen=True)
class ParameterRow:
    name: str
    type: str
    default: str
    range: str
    live: bool
    description: str


@dataclass(frozen=True)
class NodeInterfaces:
    entry: NodeEntry
    node_name: str
    endpoints: tuple[Endpoint, ...]
    parameters: tuple[ParameterRow, ...]


def qos_text(qos: QoSProfile) -> str:
    """`reliable, volatile, keep_last 10` and the like."""
    history = qos.history.name.lower()
    depth = f" {qos.depth}" if history == "keep_last" else ""
    return f"{qos.reliability.name.lower()}, {qos.durability.name.lower()}, {history}{depth}"


def _type(types: Sequence[str]) -> str:
    return ", ".join(t.replace("/msg/", "/").replace("/srv/", "/") for t in types)


def _value_text(value: Any) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    return repr(value)


def _wait(condition: Callable[[], bool], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError("the node's entities did not appear in the ROS graph")
        time.sleep(0.02)


def describe_node(entry: NodeEntry, *, domain_id: int, timeout_s: float = 20.0) -> NodeInterfaces:
    """Start `entry`'s node on a fresh context (domain `domain_id`), read its interfaces, destroy it."""
    from rclpy.parameter import Parameter

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node: Node | None = None
    try:
        node = entry.factory(context=context,
                             parameter_overrides=[Parameter(k, value=v) for k, v in entry.overrides.items()])
        name, ns = node.get_name(), node.get_namespace()
        own = {(p.topic_name, "pub") for p in node.publishers} | {(s.topic_name, "sub") for s in node.subscriptions}
        qos = {(p.topic_name, "pub"): p.qos_profile for p in node.publishers}
        qos.update({(s.topic_name, "sub"): s.qos_profile for s in node.subscriptions})
        children = _child_nodes(node)

        def graph() -> tuple[list[Any], list[Any], list[Any]]:
            pubs, subs, srvs = [], [], []
            for node_name in [name, *children]:
                pubs += node.get_publisher_names_and_types_by_node(node_name, ns)
                subs += node.get_subscriber_names_and_types_by_node(node_name, ns)
                srvs += node.get_service_names_and_types_by_node(node_name, ns)
            return pubs, subs, srvs

        _wait(lambda: {(t, "pub") for t, _ in graph()[0]} | {(t, "sub") for t, _ in graph()[1]} >= own, timeout_s)
        pubs, subs, srvs = graph()
        endpoints = sorted(
            {Endpoint(t, _type(ty), "pub", qos_text(qos[(t, "pub")]) if (t, "pub") in qos else "")
             for t, ty in pubs if t not in STANDARD_TOPICS}
            | {Endpoint(t, _type(ty), "sub", qos_text(qos[(t, "sub")]) if (t, "sub") in qos else "")
               for t, ty in subs if t not in STANDARD_TOPICS}
            | {Endpoint(s, _type(ty), "service") for s, ty in srvs if not s.endswith(STANDARD_SERVICE_SUFFIXES)},
            key=lambda e: ({"pub": 1, "sub": 0, "service": 2}[e.direction], e.name))
        specs = {s.name: s for s in entry.specs}
        names = sorted(n for n in node.list_parameters([], 0).names if n not in ("use_sim_time", "start_type_description_service"))
        rows = []
        for pname, d in zip(names, node.describe_parameters(names), strict=True):
            spec = specs.get(pname)
            value = spec.default if spec is not None and pname in entry.overrides else node.get_parameter(pname).value
            value = list(value) if isinstance(value, array.array) else value  # a double array as its file writes it
            if spec is not None:
                rng, type_name = spec.range_text(), spec.type_name
            else:
                rng, type_name = "", _param_type(value)
            rows.append(ParameterRow(pname, type_name, _value_text(value), rng, not d.read_only, d.description))
        return NodeInterfaces(entry, node.get_fully_qualified_name(), tuple(endpoints), tuple(rows))
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _param_type(value: Any) -> str:
    from .params import _type_name

    return _type_name(value) if not (isinstance(value, list) and not value) else "array"


def _child_nodes(node: Node) -> list[str]:
    """Nodes the node made in its own process and context for a part of its work (none today: each executable
    runs one node, and this keeps it so)."""
    prefix = node.get_name() + "_"
    return sorted({n for n, ns in node.get_node_names_and_namespaces()
                   if n.startswith(prefix) and ns == node.get_namespace()})


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_markdown(nodes: Sequence[NodeInterfaces], *, title: str, preamble: str) -> str:
    """The Markdown page: a section per node, its topics and services, then its parameters."""
    out = [f"# {title}", "", preamble.strip(), ""]
    for n in nodes:
        e = n.entry
        out += [f"## {e.executable}", "", f"`ros2 run {e.package} {e.executable}` - node `{n.node_name}`", ""]
        if e.note:
            out += [e.note.strip(), ""]
        if n.endpoints:
            out += ["| Topic or service | Type | Direction | QoS |", "|---|---|---|---|"]
            direction = {"pub": "publishes", "sub": "subscribes", "service": "service (server)"}
            out += [f"| `{p.name}` | `{p.type}` | {direction[p.direction]} | {p.qos} |" for p in n.endpoints]
            out.append("")
        live = sum(p.live for p in n.parameters)
        out += [f"Parameters: {len(n.parameters)}, {live} live, {len(n.parameters) - live} read-only.", "",
                "| Parameter | Type | Default | Range | Live | Description (unit) |", "|---|---|---|---|---|---|"]
        out += [f"| `{p.name}` | {p.type} | `{_cell(p.default)}` | {p.range} | {'live' if p.live else 'read-only'} | "
                f"{_cell(p.description)} |" for p in n.parameters]
        out.append("")
    return "\n".join(out)
