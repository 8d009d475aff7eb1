"""The Foxglove server's front: the public port, relaying to foxglove-sdk's server so both subprotocols connect.

foxglove-sdk 0.30.3 refuses ``foxglove.websocket.v1`` (HTTP 400) and has no
option to accept it; :mod:`atlantis_gnc.core.views.ws_subprotocol` says why a
relay that renames the subprotocol in the handshake is a real fix. The front
listens on the bridge's host and port, the SDK server on 127.0.0.1 and a free
port; each client connection gets its own connection to the SDK server, its
handshake rewritten, then every byte relayed both ways as it comes (a slow
client slows its own relay only, and the SDK's per-client backlog drops its
oldest data as it does for a direct client). asyncio streams in a thread of
their own; no rclpy.
"""

from __future__ import annotations

import asyncio
import socket
import threading

from atlantis_gnc.core.views.ws_subprotocol import client_response, upstream_request

__all__ = ["SubprotocolFront", "HANDSHAKE_TIMEOUT_S"]

HANDSHAKE_TIMEOUT_S = 10.0
"""A client that has not sent its opening request within this much time is dropped, s."""
_CHUNK_BYTES = 1 << 16
_HEAD_LIMIT_BYTES = 1 << 16
_STOP_TIMEOUT_S = 10.0


class SubprotocolFront:
    """Serves `host`:`port` (0: any free port, see :attr:`port`) and relays to 127.0.0.1:`upstream_port`.

    The listening socket is bound in the constructor: a taken port raises OSError there.
    """

    def __init__(self, *, host: str, port: int, upstream_port: int) -> None:
        self.upstream_port = upstream_port
        family = socket.AF_INET6 if ":" in host else socket.AF_INET  # "::" binds every IPv6 (and mapped IPv4) address
        self.sock = socket.create_server((host, port), family=family)
        self.port = int(self.sock.getsockname()[1])
        self.loop = asyncio.new_event_loop()
        self.tasks: set[asyncio.Task[None]] = set()
        self.thread = threading.Thread(target=self.loop.run_forever, name="foxglove_front", daemon=True)
        self.thread.start()
        self.server = asyncio.run_coroutine_threadsafe(self._start(), self.loop).result()
        self.stopped = False

    async def _start(self) -> asyncio.Server:
        return await asyncio.start_server(self._serve, sock=self.sock, limit=_HEAD_LIMIT_BYTES)

    def stop(self) -> None:
        """Closes the port and every relayed connection; idempotent."""
        if self.stopped:
            return
        self.stopped = True
        asyncio.run_coroutine_threadsafe(self._shutdown(), self.loop).result(timeout=_STOP_TIMEOUT_S)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(timeout=_STOP_TIMEOUT_S)
        if not self.thread.is_alive():
            self.loop.close()

    async def _shutdown(self) -> None:
        self.server.close()
        for task in list(self.tasks):
            task.cancel()
        await asyncio.gather(*self.tasks, return_exceptions=True)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        if task is not None:
            self.tasks.add(task)  # type: ignore[arg-type]  # start_server's callback task returns None
        upstream: asyncio.StreamWriter | None = None
        try:
            async with asyncio.timeout(HANDSHAKE_TIMEOUT_S):
                head = await reader.readuntil(b"\r\n\r\n")
                shake = upstream_request(head)
                up_reader, upstream = await asyncio.open_connection("127.0.0.1", self.upstream_port,
                                                                    limit=_HEAD_LIMIT_BYTES)
                upstream.write(shake.request)
                answer = await up_reader.readuntil(b"\r\n\r\n")
            writer.write(client_response(answer, shake.answer_as))
            await writer.drain()
            await asyncio.gather(_pipe(reader, upstream), _pipe(up_reader, writer), return_exceptions=True)
        except (OSError, TimeoutError, asyncio.IncompleteReadError, asyncio.LimitOverrunError):
            pass  # a client that left or never spoke: nothing to relay; the SDK logs its own refusals
        finally:
            for end in (writer, upstream):
                if end is not None:
                    end.close()
            if task is not None:
                self.tasks.discard(task)  # type: ignore[arg-type]


async def _pipe(source: asyncio.StreamReader, sink: asyncio.StreamWriter) -> None:
    """Copies `source` to `sink` until either end closes, then closes `sink` (which ends the other direction)."""
    try:
        while chunk := await source.read(_CHUNK_BYTES):
            sink.write(chunk)
            await sink.drain()
    finally:
        sink.close()
