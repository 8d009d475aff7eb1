"""The WebSocket handshake of the Foxglove server's front: ``foxglove.websocket.v1`` clients on foxglove-sdk.

foxglove-sdk 0.30.3's server accepts only the subprotocols ``foxglove.sdk.v1``
and ``foxglove.sdk.v1.1`` (its handshake answers HTTP 400 to any other, and
it has no option to add one), while the Foxglove WebSocket protocol's clients
before the SDK (older Foxglove and Lichtblick apps, ``@foxglove/ws-protocol``,
roslibjs-foxglove) offer only ``foxglove.websocket.v1``. Foxglove's
maintainers state that ``foxglove.sdk.v1`` is, for now, the same protocol
under a new name. The bridge's front therefore relays each TCP connection to
the SDK server byte for byte and rewrites only the handshake: a request that
offers ``foxglove.websocket.v1`` and none of the SDK's names goes up offering
``foxglove.sdk.v1``, and the SDK's 101 answer goes back naming
``foxglove.websocket.v1`` (RFC 6455's ``Sec-WebSocket-Accept`` depends on the
key only, so it stays valid). Every other request goes through unchanged:
``foxglove.sdk.v1`` clients talk to the SDK as if there were no front, and
requests with no known subprotocol get the SDK's 400.

Pure: bytes in, bytes out.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LEGACY_SUBPROTOCOL", "SDK_SUBPROTOCOLS", "UPSTREAM_SUBPROTOCOL", "Handshake", "offered_subprotocols",
           "upstream_request", "client_response"]

LEGACY_SUBPROTOCOL = "foxglove.websocket.v1"
"""The Foxglove WebSocket protocol's name before the SDK (ws-protocol's spec, foxglove_bridge 0.8)."""

SDK_SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.sdk.v1.1")
"""The names foxglove-sdk 0.30.3's server accepts (measured: any other is refused with HTTP 400)."""

UPSTREAM_SUBPROTOCOL = "foxglove.sdk.v1"
"""What the front asks the SDK for on a legacy client's behalf: the version named the same as websocket.v1."""

_HEADER = b"sec-websocket-protocol"
_END = b"\r\n\r\n"


@dataclass(frozen=True)
class Handshake:
    """A client's opening request as the SDK server gets it, and the subprotocol to name back to the client."""

    request: bytes
    answer_as: str | None
    """``foxglove.websocket.v1`` if the request was rewritten (the SDK's answer must be too), else None."""


def _split(head: bytes) -> tuple[list[bytes], bytes] | None:
    """The lines of an HTTP head up to its blank line, and what follows it; None if there is no blank line."""
    end = head.find(_END)
    if end < 0:
        return None
    return head[:end].split(b"\r\n"), head[end + len(_END):]


def _is_protocol_header(line: bytes) -> bool:
    name, colon, _ = line.partition(b":")
    return bool(colon) and name.strip().lower() == _HEADER


def offered_subprotocols(head: bytes) -> tuple[str, ...]:
    """The subprotocols an HTTP request head offers, in order (every ``Sec-WebSocket-Protocol`` header, comma lists)."""
    split = _split(head)
    if split is None:
        return ()
    offered: list[str] = []
    for line in split[0][1:]:
        if _is_protocol_header(line):
            value = line.partition(b":")[2].decode("latin-1")
            offered += [name.strip() for name in value.split(",") if name.strip()]
    return tuple(offered)


def upstream_request(head: bytes) -> Handshake:
    """`head` (a request head and anything after it) as the SDK server must get it (module doc)."""
    offered = offered_subprotocols(head)
    split = _split(head)
    if split is None or LEGACY_SUBPROTOCOL not in offered or any(name in SDK_SUBPROTOCOLS for name in offered):
        return Handshake(head, None)
    lines, rest = split
    kept = [line for line in lines if not _is_protocol_header(line)]
    kept.append(b"Sec-WebSocket-Protocol: " + UPSTREAM_SUBPROTOCOL.encode())
    return Handshake(b"\r\n".join(kept) + _END + rest, LEGACY_SUBPROTOCOL)


def client_response(head: bytes, answer_as: str | None) -> bytes:
    """The SDK server's answer `head` as the client must get it: a 101 names `answer_as` if given."""
    split = _split(head)
    if answer_as is None or split is None:
        return head
    lines, rest = split
    status = lines[0].split(b" ", 2)
    if len(status) < 2 or status[1] != b"101":
        return head
    lines = [b"Sec-WebSocket-Protocol: " + answer_as.encode() if _is_protocol_header(line) else line for line in lines]
    return b"\r\n".join(lines) + _END + rest
