"""The ``ros2msg`` schema of a ROS 2 message type, as foxglove_bridge builds it.

Pure (no rclpy, no foxglove import): the caller reads the ``.msg`` files
(``share/<pkg>/msg/<Type>.msg`` of the installed package) and passes the
reader in. The schema is the root type's ``.msg`` text followed by the text of
every type it depends on, directly or not, each once, depth first in sorted
order, each after a line of 80 ``=`` and a line ``MSG: pkg/Type``::

    <text of pkg/msg/Root>
    ================================================================================
    MSG: std_msgs/Header
    <text of std_msgs/Header>
    ================================================================================
    MSG: builtin_interfaces/Time
    <text of builtin_interfaces/Time>

This is the layout foxglove_bridge (foxglove-sdk's ROS 2 bridge,
``message_definition_cache.cpp``) sends and that MCAP's ``ros2msg`` schema
encoding names; Foxglove and rosbags (``get_types_from_msg``) parse it.
"""

from __future__ import annotations

from collections.abc import Callable

from atlantis_gnc.core.common.errors import MessageDefinitionError

__all__ = ["PRIMITIVE_TYPES", "SEPARATOR", "split_type_name", "msg_dependencies", "message_definition",
           "split_service_name", "service_definitions"]

PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
})
"""The built-in field types of a ROS 2 .msg file (foxglove_bridge's list, with ``wstring``)."""

SEPARATOR = "=" * 80
"""The line between two definitions of a ros2msg schema."""

MsgReader = Callable[[str, str], str]
"""``read(package, type)``: the text of ``share/<package>/msg/<type>.msg``; raises MessageDefinitionError."""


def split_type_name(type_name: str) -> tuple[str, str]:
    """``(package, type)`` of a message type named ``pkg/msg/Type`` (graph names) or ``pkg/Type`` (.msg fields).

    Raises
    ------
    MessageDefinitionError
        If the name is not of those forms (services' and actions' types, ``pkg/srv/...``, have no .msg file).
    """
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        package, name = parts[0], parts[2]
    elif len(parts) == 2:
        package, name = parts
    else:
        raise MessageDefinitionError(f"{type_name!r}: expected a message type 'pkg/msg/Type' or 'pkg/Type'")
    if not (package and name and package.replace("_", "a").isalnum() and name.replace("_", "a").isalnum()):
        raise MessageDefinitionError(f"{type_name!r}: expected a message type 'pkg/msg/Type' or 'pkg/Type'")
    return package, name


def msg_dependencies(text: str, package: str) -> tuple[str, ...]:
    """The message types a .msg text's fields name, as ``pkg/Type`` (a bare ``Type`` is of `package`), sorted.

    Comments (``#`` to the end of the line) are skipped; array (``[]``, ``[N]``, ``[<=N]``) and string
    bounds (``string<=N``) are not part of a type; constants (``int32 X=1``) are fields of a primitive type.
    """
    found: set[str] = set()
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if len(words) < 2:
            continue
        field_type = words[0].split("[", 1)[0].split("<=", 1)[0]
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return tuple(sorted(found))


def message_definition(type_name: str, read: MsgReader) -> str:
    """The ros2msg schema of `type_name` (``pkg/msg/Type``): its .msg text and its dependencies' (module doc).

    Raises
    ------
    MessageDefinitionError
        If `type_name` or a dependency is not a message type, or `read` cannot find its .msg file.
    """
    package, message = split_type_name(type_name)
    return _with_dependencies(read(package, message), package, read)


def _with_dependencies(root_text: str, root_package: str, read: MsgReader) -> str:
    seen: set[tuple[str, str]] = set()

    def expand(text: str, package: str) -> str:
        for dependency in msg_dependencies(text, package):
            key = split_type_name(dependency)
            if key in seen:
                continue
            seen.add(key)
            text += f"\n{SEPARATOR}\nMSG: {dependency}\n" + expand(read(*key), key[0])
        return text

    return expand(root_text, root_package)


def split_service_name(type_name: str) -> tuple[str, str]:
    """``(package, service)`` of a service type named ``pkg/srv/Service``.

    Raises
    ------
    MessageDefinitionError
        If the name is not of that form.
    """
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "srv" or not all(part.replace("_", "a").isalnum() for part in parts):
        raise MessageDefinitionError(f"{type_name!r}: expected a service type 'pkg/srv/Service'")
    return parts[0], parts[2]


def service_definitions(type_name: str, srv_text: str, read: MsgReader) -> tuple[str, str]:
    """The ros2msg schemas of a service's request and response (``pkg/srv/Service_Request``, ``_Response``):
    the two halves of its .srv text `srv_text` (split at the line ``---``), each with its dependencies.

    Raises
    ------
    MessageDefinitionError
        If `type_name` is not a service type, `srv_text` has no ``---`` line, or a dependency cannot be read.
    """
    package, service = split_service_name(type_name)
    lines = srv_text.splitlines(keepends=True)
    cut = [i for i, line in enumerate(lines) if line.strip() == "---"]
    if not cut:
        raise MessageDefinitionError(f"{type_name}: its .srv has no '---' line between request and response")
    request, response = "".join(lines[:cut[0]]), "".join(lines[cut[0] + 1:])
    return _with_dependencies(request, package, read), _with_dependencies(response, package, read)
