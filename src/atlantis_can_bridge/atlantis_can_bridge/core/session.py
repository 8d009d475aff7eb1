"""The bus session: the bus handle, its opening and reopening with back-off, and the receive thread.

:class:`BusSession` holds the open bus (or none), runs the receive thread and
asks :class:`.link.BusLink` (the state machine: when to reopen, how long to
back off, what to say) at each event. It neither decodes frames nor logs: a
received frame goes to `on_frame`, a line to say goes to `report` with its
level, a receive thread that dies anyway goes to `on_death`.

Threading contract
------------------
- :meth:`BusSession.start` starts the receive thread (once). That thread
  alone calls `on_frame`, in the order the frames came, and `on_death`.
- :meth:`BusSession.ensure_bus`, :meth:`BusSession.send`,
  :meth:`BusSession.handler_failed` and :meth:`BusSession.lost` may be
  called from any thread (the executor sends, the receive thread receives).
  `lock` guards the handle: opening and closing are serialized, and a
  caller holding an open bus keeps using it without the lock (a bus closed
  meanwhile fails its call, which is counted as any failure).
- `link_lock` guards `link`; it is a leaf lock (nothing is taken while it
  is held). A caller that reports other events to the link (frames, sends)
  takes it too.
- `report` may be called from any of those threads, with or without `lock`
  held, never with `link_lock` held.
- :meth:`BusSession.stop` (the owner, once): the receive thread is asked to
  stop and joined (bounded), then the bus is closed.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, Literal, Protocol

import can

from .diagnostics import LinkSnapshot
from .link import BusLink, LinkAction

__all__ = ["BusSession", "BusWrapper", "ReportLevel"]

ReportLevel = Literal["debug", "info", "warning", "error"]


class BusWrapper(Protocol):
    """What a test executable wraps the opened bus in (its `wrap` is the session's `wrap`)."""

    def wrap(self, bus: Any) -> Any:
        """The bus the bridge uses in place of `bus` (same recv/send/shutdown)."""

    def describe(self) -> str:
        """One phrase for the start-up log line."""

    def values(self) -> dict[str, object]:
        """Extra key/values of the bus diagnostics."""


class BusSession:
    """One bus, opened when needed, reopened as the link says; frames received on a thread of its own.

    `open_bus()` opens the interface (any exception: a failed attempt, retried with back-off); `wrap(bus)`
    gives what is used of it (a test executable's fault injection; by default the bus itself); `describe`:
    the bus as the lines name it; `receive_timeout_s`: the longest a recv blocks (how soon a stop is seen); `clock`: a
    monotonic clock, s.
    """

    def __init__(self, *, open_bus: Callable[[], Any], wrap: Callable[[Any], Any] = lambda bus: bus, link: BusLink, describe: str, receive_timeout_s: float,
                 on_frame: Callable[[Any], None], report: Callable[[ReportLevel, str], None],
                 on_death: Callable[[BaseException], None], clock: Callable[[], float] = time.monotonic) -> None:
        if not receive_timeout_s > 0:
            raise ValueError(f"receive_timeout_s must be > 0; found {receive_timeout_s!r}")
        self.open_bus, self.wrap, self.link, self.describe = open_bus, wrap, link, describe
        self.receive_timeout_s = receive_timeout_s
        self.on_frame, self.report, self.on_death, self.clock = on_frame, report, on_death, clock
        self.lock = threading.Lock()  # the bus handle
        self.link_lock = threading.Lock()  # the link state machine (a leaf lock: nothing is taken while it is held)
        self.bus: Any = None  # the open bus, or None
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._receive_thread, name="can_receive", daemon=True)

    def start(self) -> None:
        """Start the receive thread (it opens the bus)."""
        self.thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the receive thread (waiting at most `timeout_s`) and close the bus."""
        self.stopping.set()
        if self.thread.is_alive():
            self.thread.join(timeout=timeout_s)
        with self.lock:
            bus, self.bus = self.bus, None
        if bus is not None:
            bus.shutdown()

    def ensure_bus(self) -> Any:
        """The open bus; opened now if it is not and the link's back-off allows; None otherwise."""
        bus = self.bus  # every receive turn and send: the open bus needs no lock (a closing one fails and is counted)
        if bus is not None:
            return bus
        with self.lock:
            if self.bus is not None:
                return self.bus
            now = self.clock()
            with self.link_lock:
                if not self.link.may_open(now):
                    return None
            try:
                raw = self.open_bus()
            except Exception as exc:  # noqa: BLE001 (any failure to open is a failed attempt, retried with back-off)
                with self.link_lock:
                    line = self.link.open_failed(now, f"{type(exc).__name__}: {exc}")
                self.report("warning", f"{self.describe}: {line}")
                return None
            with self.link_lock:
                line = self.link.opened(now)
            self.bus = self.wrap(raw)
            if line == "bus open":
                self.report("info", f"{self.describe}: {line}")
            else:  # the loss's line said it; the back-off reset will say the episode is over
                self.report("debug", f"{self.describe}: {line}")
            return self.bus

    def send(self, name: str, frame_id: int, data: bytes, *, timeout_s: float) -> bool:
        """Send one standard-id frame (`name` for the counts and lines), waiting at most `timeout_s`; False when it
        did not go out: no open bus (`send_bus_closed`), or a failed send, counted and judged by the link (the bus is
        reopened only when it says the interface is down)."""
        bus = self.ensure_bus()
        if bus is None:
            with self.link_lock:
                self.link.counts["send_bus_closed"] += 1
            return False
        try:
            bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False), timeout=timeout_s)
        except Exception as exc:  # noqa: BLE001 (a failed send never takes the receive side down)
            with self.link_lock:
                verdict = self.link.send_error(self.clock(), exc, name)
                consecutive = self.link.consecutive_send_down
            if verdict.log:
                self.report("error", verdict.log)
            if verdict.action is LinkAction.REOPEN:
                self.lost(f"send failed {consecutive} times in a row with the interface down ({exc})")
            return False
        with self.link_lock:
            self.link.sent(self.clock())
        return True

    def handler_failed(self, exc: BaseException, where: str) -> None:
        """An exception in the owner's handling (`where`: what it was doing), counted by the link; said the first
        time of its kind."""
        with self.link_lock:
            line = self.link.handler_error(exc, where)
        if line:
            self.report("error", line)

    def link_snapshot(self) -> LinkSnapshot:
        """The link now, taken under its lock (for the diagnostics)."""
        with self.link_lock:
            link = self.link
            return LinkSnapshot(dict(link.counts), link.state, link.step, link.last_error, link.bus_off_for_s(self.clock()))

    def lost(self, reason: str) -> None:
        """Close the bus; the link schedules the reopening (one line per back-off step)."""
        with self.lock:
            bus, self.bus = self.bus, None
            with self.link_lock:
                line = self.link.lost(self.clock(), reason)
        if bus is not None:
            try:
                bus.shutdown()
            except Exception:  # noqa: BLE001 (a bus that is already gone may fail to close; nothing to do about it)
                with self.link_lock:
                    self.link.counts["close_failures"] += 1
        self.report("error", f"{self.describe}: {line}")

    def _receive_thread(self) -> None:
        """The receive loop; a BaseException that gets through it goes to `on_death` (unless stopping)."""
        try:
            self._receive_loop()
        except BaseException as exc:  # noqa: BLE001 (the last resort: the owner must not stay up deaf)
            if not self.stopping.is_set():
                self.on_death(exc)

    def _receive_loop(self) -> None:
        timeout = self.receive_timeout_s
        while not self.stopping.is_set():
            bus = self.ensure_bus()
            if bus is None:
                self.stopping.wait(timeout)
                continue
            with self.link_lock:
                now = self.clock()
                verdict = self.link.tick(now)
            if verdict.action is LinkAction.REOPEN:
                with self.link_lock:
                    bus_off_s = self.link.bus_off_for_s(now)
                self.lost(f"bus-off reported and not cleared for {bus_off_s:.2f} s")
                continue
            if verdict.log:
                self.report("info", f"{self.describe}: {verdict.log}")
            try:
                msg = bus.recv(timeout=timeout)
            except Exception as exc:  # noqa: BLE001 (any failure of recv is counted; the link decides)
                if self.stopping.is_set():
                    break
                with self.link_lock:
                    verdict = self.link.receive_error(self.clock(), exc)
                    consecutive = self.link.consecutive_receive_errors
                if verdict.log:
                    self.report("error", verdict.log)
                if verdict.action is LinkAction.REOPEN:
                    self.lost(f"receive failed {consecutive} times in a row ({type(exc).__name__}: {exc})")
                else:
                    self.stopping.wait(timeout)  # a recv that raises at once must not spin; frames wait in the queue
                continue
            if msg is None:
                continue
            try:
                self.on_frame(msg)
            except Exception as exc:  # noqa: BLE001 (one frame's handling failed: counted, the next one comes)
                with self.link_lock:
                    line = self.link.handler_error(exc, f"0x{msg.arbitration_id:03X}")
                if line:
                    self.report("error", line)
