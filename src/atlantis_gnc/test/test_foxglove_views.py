"""The pure parts of the Foxglove server: ros2msg schemas (atlantis_gnc.core.views.ros2msg) and the
subprotocol front's handshake rewriting (atlantis_gnc.core.views.ws_subprotocol)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from atlantis_gnc.core.common.errors import MessageDefinitionError
from atlantis_gnc.core.views import ros2msg, ws_subprotocol
from atlantis_gnc.core.views.ros2msg import SEPARATOR, message_definition, msg_dependencies, split_type_name
from atlantis_gnc.core.views.ws_subprotocol import Handshake, client_response, offered_subprotocols, upstream_request

FILES = {
    ("pkg", "Root"): "# a comment naming Fake/Type x\nstd_msgs/Header header\nLeaf[] leaves\nint32 N=3\n"
                     "string<=8 name\npkg/Leaf[<=2] more  # again\n",
    ("pkg", "Leaf"): "float64 value\nbuiltin_interfaces/Time stamp\n",
    ("std_msgs", "Header"): "builtin_interfaces/Time stamp\nstring frame_id\n",
    ("builtin_interfaces", "Time"): "int32 sec\nuint32 nanosec\n",
}


def read(package: str, name: str) -> str:
    try:
        return FILES[(package, name)]
    except KeyError:
        raise MessageDefinitionError(f"{package}/msg/{name}: no such file") from None


def test_dependencies_skip_primitives_comments_and_bounds():
    assert msg_dependencies(FILES[("pkg", "Root")], "pkg") == ("pkg/Leaf", "std_msgs/Header")
    assert msg_dependencies("wstring w\nbool[4] b\n\n  # only a comment\n", "pkg") == ()


def test_the_schema_is_foxglove_bridge_s_layout():
    """Root text, then each dependency once, depth first in sorted order, after '=' * 80 and 'MSG: pkg/Type'."""
    want = (FILES[("pkg", "Root")]
            + f"\n{SEPARATOR}\nMSG: pkg/Leaf\n" + FILES[("pkg", "Leaf")]
            + f"\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n" + FILES[("builtin_interfaces", "Time")]
            + f"\n{SEPARATOR}\nMSG: std_msgs/Header\n" + FILES[("std_msgs", "Header")])
    assert message_definition("pkg/msg/Root", read) == want
    assert len(SEPARATOR) == 80 and set(SEPARATOR) == {"="}


def test_rosbags_parses_the_schema_of_an_installed_type_as_its_own_store_defines_it():
    """Two implementations agree: our schema of geometry_msgs/PointStamped from the installed .msg files, parsed by
    rosbags, gives the field definitions of rosbags' own Jazzy store, dependencies included."""
    def read_installed(package: str, name: str) -> str:  # as the bridge reads them, through the ament index
        return (Path(get_package_share_directory(package)) / "msg" / f"{name}.msg").read_text()

    schema = message_definition("geometry_msgs/msg/PointStamped", read_installed)
    assert f"{SEPARATOR}\nMSG: std_msgs/Header\n" in schema and "MSG: builtin_interfaces/Time\n" in schema
    parsed = get_types_from_msg(schema, "geometry_msgs/msg/PointStamped")
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    assert set(parsed) == {"geometry_msgs/msg/PointStamped", "std_msgs/msg/Header", "builtin_interfaces/msg/Time",
                           "geometry_msgs/msg/Point"}
    for name, definition in parsed.items():
        assert definition == jazzy.fielddefs[name], name


def test_missing_definitions_and_non_message_types_are_one_error():
    with pytest.raises(MessageDefinitionError, match="pkg/msg/Missing: no such file"):
        message_definition("pkg/msg/Missing", read)
    with pytest.raises(MessageDefinitionError, match="pkg/msg/Gone: no such file"):
        message_definition("pkg/msg/Root", lambda p, n: "pkg/Gone g\n" if n == "Root" else read(p, n))
    with pytest.raises(MessageDefinitionError, match="expected a message type"):
        split_type_name("std_srvs/srv/SetBool_Request")
    with pytest.raises(MessageDefinitionError, match="expected a message type"):
        split_type_name("pkg/msg/")
    assert split_type_name("std_msgs/Header") == split_type_name("std_msgs/msg/Header") == ("std_msgs", "Header")


def request(*protocol_headers: str, body: bytes = b"") -> bytes:
    lines = ["GET / HTTP/1.1", "Host: 127.0.0.1:8765", "Upgrade: websocket", "Connection: Upgrade",
             "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==", *protocol_headers, "Sec-WebSocket-Version: 13"]
    return ("\r\n".join(lines) + "\r\n\r\n").encode() + body


def test_a_legacy_request_goes_up_as_foxglove_sdk_v1_and_its_answer_comes_back_renamed():
    shake = upstream_request(request("sec-websocket-protocol: foxglove.websocket.v1", body=b"\x81\x00"))
    assert shake.answer_as == "foxglove.websocket.v1"
    assert offered_subprotocols(shake.request) == ("foxglove.sdk.v1",)
    assert shake.request.endswith(b"\r\n\r\n\x81\x00")  # whatever followed the head is relayed as it came
    assert b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n" in shake.request
    answer = (b"HTTP/1.1 101 Switching Protocols\r\nconnection: Upgrade\r\nupgrade: websocket\r\n"
              b"sec-websocket-protocol: foxglove.sdk.v1\r\nsec-websocket-accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo=\r\n\r\n\x81")
    renamed = client_response(answer, shake.answer_as)
    assert renamed == answer.replace(b"sec-websocket-protocol: foxglove.sdk.v1",
                                     b"Sec-WebSocket-Protocol: foxglove.websocket.v1")


@pytest.mark.parametrize("headers", [
    ("Sec-WebSocket-Protocol: foxglove.sdk.v1",),
    ("Sec-WebSocket-Protocol: foxglove.websocket.v1, foxglove.sdk.v1",),
    ("Sec-WebSocket-Protocol: foxglove.websocket.v1", "Sec-WebSocket-Protocol: foxglove.sdk.v1.1"),
    ("Sec-WebSocket-Protocol: something.else",),
    (),
])
def test_other_requests_go_up_unchanged(headers):
    head = request(*headers)
    assert upstream_request(head) == Handshake(head, None)
    assert client_response(b"HTTP/1.1 400 Bad Request\r\n\r\nMissing", None) == b"HTTP/1.1 400 Bad Request\r\n\r\nMissing"


def test_refusals_and_partial_heads_are_left_alone():
    refusal = b"HTTP/1.1 400 Bad Request\r\ncontent-length: 7\r\n\r\nrefused"
    assert client_response(refusal, "foxglove.websocket.v1") == refusal
    partial = b"GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n"
    assert upstream_request(partial) == Handshake(partial, None) and offered_subprotocols(partial) == ()
    assert ws_subprotocol.UPSTREAM_SUBPROTOCOL in ws_subprotocol.SDK_SUBPROTOCOLS
    assert "wstring" in ros2msg.PRIMITIVE_TYPES


def test_a_service_s_request_and_response_schemas_are_its_halves_with_their_dependencies():
    srv = "# set a thing\nLeaf leaf\nbool data\n---\nbool success\nstd_msgs/Header header\n"
    request, response = ros2msg.service_definitions("pkg/srv/Set", srv, read)
    assert request == ("# set a thing\nLeaf leaf\nbool data\n" + f"\n{SEPARATOR}\nMSG: pkg/Leaf\n" + FILES[("pkg", "Leaf")]
                       + f"\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n" + FILES[("builtin_interfaces", "Time")])
    assert response == ("bool success\nstd_msgs/Header header\n" + f"\n{SEPARATOR}\nMSG: std_msgs/Header\n"
                        + FILES[("std_msgs", "Header")] + f"\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n"
                        + FILES[("builtin_interfaces", "Time")])
    assert ros2msg.service_definitions("std_srvs/srv/Empty", "---\n", read) == ("", "")


def test_service_errors_say_what_was_expected():
    with pytest.raises(MessageDefinitionError, match="no '---' line"):
        ros2msg.service_definitions("pkg/srv/Set", "bool data\n", read)
    with pytest.raises(MessageDefinitionError, match="expected a service type"):
        ros2msg.split_service_name("pkg/msg/Set")
    with pytest.raises(MessageDefinitionError, match="pkg/msg/Gone: no such file"):
        ros2msg.service_definitions("pkg/srv/Set", "pkg/Gone g\n---\n", read)


def test_these_cores_import_neither_rclpy_nor_foxglove():
    code = ("import sys, atlantis_gnc.core.views.ros2msg, atlantis_gnc.core.views.ws_subprotocol\n"
            "bad = [m for m in sys.modules if m.startswith(('rclpy', 'foxglove', 'asyncio')) or m.endswith('_msgs')]\n"
            "print(bad); sys.exit(1 if bad else 0)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
