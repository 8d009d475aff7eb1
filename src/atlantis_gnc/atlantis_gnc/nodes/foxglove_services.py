"""The ROS graph's services in Foxglove (the Services capability), as foxglove_bridge offers them.

:class:`RosServiceRelay` advertises each service of the graph
(``get_service_names_and_types``, every namespace) with its request and
response schemas (``ros2msg``, from the installed ``share/<pkg>/srv``; CDR
payloads) each time :meth:`RosServiceRelay.discover` runs, and withdraws those
gone. A call arrives on one of the SDK's blocking threads: the request's CDR
goes to the node's executor, which makes the ROS client on first use (on its
own thread, as rclpy wants), waits for the server to be matched, calls it, and
hands the response's CDR back; the SDK's thread waits at most
:data:`CALL_TIMEOUT_S`, and an error (no server, a refused request) is the
call's failure message to the client. A service type with no ``.srv`` here is
not advertised, said once.
"""

from __future__ import annotations

import importlib
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from foxglove.websocket import WebSocketServer
from rclpy.client import Client as RosClient
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.task import Future

import foxglove
from atlantis_gnc.core.common.errors import MessageDefinitionError
from atlantis_gnc.core.views.ros2msg import service_definitions, split_service_name
from atlantis_gnc.nodes.foxglove_graph import read_msg_file

__all__ = ["RosServiceRelay", "CALL_TIMEOUT_S", "read_srv_file"]

CALL_TIMEOUT_S = 10.0
"""A service call from Foxglove fails if its ROS server has not answered within this much time, s."""


def read_srv_file(package: str, name: str) -> str:
    """The text of the installed ``share/<package>/srv/<name>.srv`` (through the ament index)."""
    try:
        return (Path(get_package_share_directory(package)) / "srv" / f"{name}.srv").read_text(encoding="utf-8")
    except (PackageNotFoundError, OSError, UnicodeDecodeError) as exc:
        raise MessageDefinitionError(f"{package}/srv/{name}: no readable .srv in the ament index ({exc})") from exc


@dataclass
class _Call:
    service: str
    payload: bytes
    deadline_s: float
    done: threading.Event = field(default_factory=threading.Event)
    response: bytes = b""
    error: str = ""


class RosServiceRelay:
    """Every service of `node`'s graph on `server` (module doc); :meth:`tick` runs on the node's executor."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.server: WebSocketServer | None = None  # set once the server runs (it needs the listener first)
        self.advertised: dict[str, str] = {}  # service -> type
        self.refused: set[str] = set()  # services the SDK would not take
        self.types: dict[str, Any] = {}  # type -> service class, or None: cannot
        self.clients: dict[str, RosClient] = {}
        self.lock = threading.Lock()
        self.calls: list[_Call] = []  # from the SDK's threads, not yet sent

    def discover(self) -> None:
        """Advertise the graph's new services, withdraw those gone (a service of one type only)."""
        if self.server is None:
            return
        graph = {name: types[0] for name, types in self.node.get_service_names_and_types() if len(types) == 1}
        gone = [name for name, type_name in self.advertised.items() if graph.get(name) != type_name]
        if gone:
            self.server.remove_services(gone)  # names it advertised: nothing to refuse
            for name in gone:
                del self.advertised[name]
                client = self.clients.pop(name, None)
                if client is not None:
                    self.node.destroy_client(client)
        new = {name: type_name for name, type_name in sorted(graph.items())
               if name not in self.advertised and name not in self.refused and self._resolve(type_name) is not None}
        if not new:
            return
        services = {name: self._service(name, type_name) for name, type_name in new.items()}
        try:
            self.server.add_services(list(services.values()))
            self.advertised.update(new)
        except Exception:  # the SDK raises its own error types: find the one it refuses, offer the others
            for name, service in services.items():
                try:
                    self.server.add_services([service])
                    self.advertised[name] = new[name]
                except Exception as exc:  # as above; a refused service must not stop the node
                    self.refused.add(name)
                    self.node.get_logger().warning(f"service not offered to Foxglove: {name}: {exc}")

    def _resolve(self, type_name: str) -> Any:
        if type_name not in self.types:
            try:
                package, name = split_service_name(type_name)
                module = importlib.import_module(f"{package}.srv")
                self.types[type_name] = (getattr(module, name), service_definitions(
                    type_name, read_srv_file(package, name), read_msg_file))
            except (MessageDefinitionError, ImportError, AttributeError) as exc:
                self.types[type_name] = None
                self.node.get_logger().info(f"service type not offered to Foxglove: {type_name}: {exc}")
        return self.types[type_name]

    def _service(self, name: str, type_name: str) -> foxglove.Service:
        request, response = self.types[type_name][1]

        def schema(suffix: str, text: str) -> foxglove.MessageSchema:
            return foxglove.MessageSchema(encoding="cdr", schema=foxglove.Schema(
                name=type_name + suffix, encoding="ros2msg", data=text.encode()))

        return foxglove.Service(name, schema=foxglove.ServiceSchema(
            type_name, request=schema("_Request", request), response=schema("_Response", response)),
            handler=self.handle)

    # --- the SDK's blocking threads ----------------------------------------------

    def handle(self, request: foxglove.ServiceRequest) -> bytes:
        call = _Call(request.service_name, bytes(request.payload), time.monotonic() + CALL_TIMEOUT_S)
        with self.lock:
            self.calls.append(call)
        if not call.done.wait(CALL_TIMEOUT_S):
            raise TimeoutError(f"{call.service}: no answer within {CALL_TIMEOUT_S} s")
        if call.error:
            raise RuntimeError(call.error)
        return call.response

    # --- the executor's thread ---------------------------------------------------

    def tick(self) -> None:
        """Send the calls whose server is matched; fail those past their deadline."""
        with self.lock:
            calls, self.calls = self.calls, []
        waiting = []
        for call in calls:
            type_name = self.advertised.get(call.service)
            if type_name is None:
                call.error = f"{call.service}: no longer in the graph"
                call.done.set()
                continue
            client = self.clients.get(call.service)
            if client is None:
                client = self.clients[call.service] = self.node.create_client(self.types[type_name][0], call.service)
            if not client.service_is_ready():
                if time.monotonic() < call.deadline_s:
                    waiting.append(call)
                else:
                    call.error = f"{call.service}: no server matched"
                    call.done.set()
                continue
            try:
                message = deserialize_message(call.payload, self.types[type_name][0].Request)
            except Exception as exc:  # rclpy raises its own error types on a malformed CDR
                call.error = f"{call.service}: the request is not a {type_name} request ({exc})"
                call.done.set()
                continue
            client.call_async(message).add_done_callback(lambda future, call=call: _finish(call, future))
        if waiting:
            with self.lock:
                self.calls[:0] = waiting

    def close(self) -> None:
        for client in self.clients.values():
            self.node.destroy_client(client)
        self.clients.clear()


def _finish(call: _Call, future: Future) -> None:
    exception = future.exception()
    if exception is not None:
        call.error = f"{call.service}: {exception}"
    else:
        call.response = serialize_message(future.result())
    call.done.set()
