"""The ROS graph in Foxglove, as foxglove_bridge users expect it: every topic a channel, the node's parameters.

:class:`RosTopicRelay` finds the graph's topics (``get_topic_names_and_types``,
every namespace) each time :meth:`RosTopicRelay.discover` runs, advertises one
channel per topic and type (encoding ``cdr``, schema encoding ``ros2msg``, the
schema of :func:`atlantis_gnc.core.views.ros2msg.message_definition` read from
the installed ``share/<pkg>/msg``), unadvertises a topic gone from the graph,
and holds a raw subscription (the CDR bytes as received, logged as they are)
only while at least one client subscribes to the channel. The SDK's listener
callbacks run on its own thread: they record who subscribes, and the node's
executor makes and drops the subscriptions at its next :meth:`RosTopicRelay.reconcile`
(a short timer of the node's: the EventsExecutor the nodes spin in has no
guard conditions, and rclpy entities are made on the executor's thread only).

Nothing is excluded: the bridge publishes no ROS topic but rclpy's own
(``/rosout``, ``/parameter_events``) and logs nothing per relayed message, so no
relay feeds itself. A type with no ``.msg`` (services' and actions' inner
types, packages not installed here) is not advertised, said once.

:class:`NodeParameters` serves the bridge node's own parameters (Foxglove's
Parameters capability), named ``<node's full name>.<parameter>`` as
foxglove_bridge names them.
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from foxglove.websocket import ChannelView, Client, ServerListener
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo

import foxglove
from atlantis_gnc.core.common.errors import MessageDefinitionError
from atlantis_gnc.core.views.ros2msg import message_definition, split_type_name

__all__ = ["RosTopicRelay", "NodeParameters", "BridgeListener", "relay_qos", "read_msg_file", "RELAY_DEPTH"]

RELAY_DEPTH = 10
"""History of a relay subscription to a volatile topic (best effort: a late sample is dropped, never waited for)."""


def read_msg_file(package: str, name: str) -> str:
    """The text of the installed ``share/<package>/msg/<name>.msg`` (through the ament index)."""
    try:
        return (Path(get_package_share_directory(package)) / "msg" / f"{name}.msg").read_text(encoding="utf-8")
    except (PackageNotFoundError, OSError, UnicodeDecodeError) as exc:
        raise MessageDefinitionError(f"{package}/msg/{name}: no readable .msg in the ament index ({exc})") from exc


def relay_qos(publishers: Sequence[TopicEndpointInfo]) -> QoSProfile:
    """Best effort and volatile, so a viewer never holds a publisher back; transient local (matching their
    reliability and depth) if every publisher is, so a latched topic's last messages reach the viewer."""
    offers = [p.qos_profile for p in publishers]
    if not offers or any(q.durability != DurabilityPolicy.TRANSIENT_LOCAL for q in offers):
        return QoSProfile(depth=RELAY_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    return QoSProfile(depth=max(1, min(RELAY_DEPTH, max(q.depth for q in offers))),
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _message_class(type_name: str) -> Any:
    package, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as exc:
        raise MessageDefinitionError(f"{type_name}: no Python message module ({exc})") from exc


class RosTopicRelay:
    """Every topic of `node`'s graph as a channel of `context` (module doc)."""

    def __init__(self, node: Node, context: foxglove.Context, *,
                 read: Callable[[str, str], str] = read_msg_file) -> None:
        self.node, self.context, self.read = node, context, read
        self.channels: dict[tuple[str, str], foxglove.Channel] = {}  # (topic, type) -> channel
        self.keys: dict[int, tuple[str, str]] = {}  # channel id -> (topic, type)
        self.subscriptions: dict[int, Subscription] = {}  # channel id -> raw subscription
        self.schemas: dict[str, tuple[bytes, Any] | None] = {}  # type -> (schema, class); None: cannot
        self.lock = threading.Lock()
        self.demand: dict[int, set[int]] = {}  # channel id -> ids of the clients subscribed (the SDK's thread)
        self.changed = False  # a client (un)subscribed since the last reconcile

    def discover(self) -> None:
        """Advertise the graph's new topics, unadvertise those gone; then subscribe as clients ask."""
        graph = {(topic, type_name) for topic, types in self.node.get_topic_names_and_types() for type_name in types}
        for key in [k for k in self.channels if k not in graph]:
            channel = self.channels.pop(key)
            self.keys.pop(channel.id(), None)
            self._unsubscribe(channel.id())
            channel.close()
        for topic, type_name in sorted(graph - set(self.channels)):
            resolved = self._schema(type_name)
            if resolved is not None:
                channel = foxglove.Channel(topic, message_encoding="cdr", context=self.context, schema=foxglove.Schema(
                    name=type_name, encoding="ros2msg", data=resolved[0]))
                self.channels[(topic, type_name)] = channel
                self.keys[channel.id()] = (topic, type_name)
        self.reconcile(always=True)

    def _schema(self, type_name: str) -> tuple[bytes, Any] | None:
        if type_name not in self.schemas:
            try:
                self.schemas[type_name] = (message_definition(type_name, self.read).encode(), _message_class(type_name))
            except MessageDefinitionError as exc:
                self.schemas[type_name] = None
                self.node.get_logger().info(f"not relayed to Foxglove: {exc}")
        return self.schemas[type_name]

    # --- the SDK's thread --------------------------------------------------------

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        with self.lock:
            self.demand.setdefault(channel.id, set()).add(client.id)
            self.changed = True

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        with self.lock:
            self.demand.get(channel.id, set()).discard(client.id)
            self.changed = True

    # --- the executor's thread ---------------------------------------------------

    def reconcile(self, *, always: bool = False) -> None:
        """A raw subscription for each relayed channel some client subscribes to, none for the others
        (nothing to do, and nothing done, unless a client (un)subscribed since the last call or `always`)."""
        with self.lock:
            if not (self.changed or always):
                return
            self.changed = False
            self.demand = {channel_id: clients for channel_id, clients in self.demand.items() if clients}
            wanted = set(self.demand)
        for channel_id in sorted(wanted - set(self.subscriptions)):
            if channel_id in self.keys:
                self._subscribe(channel_id)
        for channel_id in sorted(set(self.subscriptions) - wanted):
            self._unsubscribe(channel_id)

    def _subscribe(self, channel_id: int) -> None:
        topic, type_name = self.keys[channel_id]
        resolved = self.schemas[type_name]
        if resolved is None:
            return
        channel, clock = self.channels[(topic, type_name)], self.node.get_clock()

        def relay(data: bytes) -> None:
            channel.log(data, log_time=clock.now().nanoseconds)

        qos = relay_qos(self.node.get_publishers_info_by_topic(topic))
        self.subscriptions[channel_id] = self.node.create_subscription(
            resolved[1], topic, cast(Any, relay), qos, raw=True)

    def _unsubscribe(self, channel_id: int) -> None:
        subscription = self.subscriptions.pop(channel_id, None)
        if subscription is not None:
            self.node.destroy_subscription(subscription)

    def close(self) -> None:
        for channel_id in list(self.subscriptions):
            self._unsubscribe(channel_id)
        for channel in self.channels.values():
            channel.close()
        self.channels.clear()
        self.keys.clear()


class NodeParameters:
    """`node`'s parameters for Foxglove's Parameters capability, named ``<full node name>.<name>``."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.prefix = node.get_fully_qualified_name() + "."

    def get(self, names: Sequence[str]) -> list[foxglove.Parameter]:
        """The parameters named (all of them if none is), unknown names left out."""
        ours = [n[len(self.prefix):] for n in names if n.startswith(self.prefix)]
        wanted = ours if names else sorted(self.node.list_parameters([], 0).names)
        found = [self.node.get_parameter(n) for n in wanted if self.node.has_parameter(n)]
        return [foxglove.Parameter(self.prefix + p.name, value=_native(p.value)) for p in found]

    def set(self, parameters: Sequence[foxglove.Parameter]) -> list[foxglove.Parameter]:
        """Sets each through rclpy (read-only ones and refused values stay); returns the values now held."""
        names = []
        for parameter in parameters:
            name = parameter.name[len(self.prefix):]
            if not parameter.name.startswith(self.prefix) or not self.node.has_parameter(name):
                continue
            names.append(parameter.name)
            current = self.node.get_parameter(name).value
            value = parameter.get_value()
            if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)  # a whole number from JSON, for a double parameter
            self.node.set_parameters([Parameter(name, value=value)])
        return self.get(names) if names else []


def _native(value: Any) -> Any:
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value


class BridgeListener(ServerListener):
    """foxglove-sdk's server listener (:class:`foxglove.websocket.ServerListener`): subscriptions go to the
    relay, parameter requests to the node's parameters."""

    def __init__(self, relay: RosTopicRelay, parameters: NodeParameters) -> None:
        self.relay, self.parameters = relay, parameters

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.relay.on_subscribe(client, channel)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self.relay.on_unsubscribe(client, channel)

    def on_get_parameters(self, client: Client, param_names: list[str],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self.parameters.get(param_names)

    def on_set_parameters(self, client: Client, parameters: list[foxglove.Parameter],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self.parameters.set(parameters)
