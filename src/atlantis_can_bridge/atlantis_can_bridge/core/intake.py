"""One received frame, from the bus to what is published: the link told, the stamp chosen, the frame accounted.

:meth:`FrameIntake.take` runs on the bus session's receive thread, once per
frame, in order:

1. an error frame is told to the link (bus-off, restarted) and counted among
   the bus's frames, never published;
2. any other frame is told to the link when it clears something (a bus-off);
3. its stamp: with bus-time stamps, a BusTime frame sets the bus time, and
   every frame carries the last BusTime's (frames before the first are
   counted as `frames_before_bus_time` and dropped); else its receive time
   (:func:`.bridge_clock.receive_stamp_ns`, the node's clock when the driver
   gives none, read only then);
4. it is decoded and counted (:class:`.accounting.FrameAccountant`, under
   `stats_lock`, which the diagnostics share); a sensor frame comes back with
   its stamp, ns, to be published.

`bus_time_ns` is written here alone and read by the executor (one int: the
bridge's :class:`.bridge_clock.BridgeTime`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import can

from .accounting import FrameAccountant
from .bridge_clock import bus_time_id, decode_bus_time_ns, receive_stamp_ns
from .bus import is_bus_off, is_restarted
from .dbc import CanCodec, DecodedFrame
from .session import BusSession

__all__ = ["FrameIntake"]


class FrameIntake:
    """The receive side's decisions (module docstring); `bus_time_stamps` from :func:`.bridge_clock.uses_bus_time`."""

    def __init__(self, *, codec: CanCodec, session: BusSession, accountant: FrameAccountant,
                 stats_lock: threading.Lock, bus_time_stamps: bool) -> None:
        self.codec, self.session, self.accountant, self.stats_lock = codec, session, accountant, stats_lock
        self.bus_time_stamps = bus_time_stamps
        self.bus_time_id = bus_time_id(codec)
        self.bus_time_ns: int | None = None
        self.frames_before_bus_time = 0

    def take(self, msg: can.Message, clock_ns: Callable[[], int]) -> tuple[DecodedFrame, int] | None:
        """The sensor frame in `msg` and its stamp (ns) to publish, or None; `clock_ns` reads the node's clock."""
        session = self.session
        if msg.is_error_frame:  # counted whatever the stamps; never a reason to stop receiving
            with session.link_lock:
                session.link.error_frame(session.clock(), bus_off=is_bus_off(msg), restarted=is_restarted(msg))
            with self.stats_lock:
                self.accountant.error_frame()
            return None
        if session.link.frame_clears:  # only this thread raises what a frame clears: no lock per healthy frame
            with session.link_lock:
                session.link.frame(session.clock())
        stamp_ns: int | None
        if self.bus_time_stamps:  # the bus time of the last BusTime frame; None before the first
            if msg.arbitration_id == self.bus_time_id and not msg.is_extended_id and not msg.is_remote_frame:
                bus_ns = decode_bus_time_ns(self.codec, msg.arbitration_id, bytes(msg.data))
                if bus_ns is not None:  # one that does not decode is the CLOCK module's decode error (account())
                    self.bus_time_ns = bus_ns
            stamp_ns = self.bus_time_ns
        else:
            stamp_ns = receive_stamp_ns(msg.timestamp, clock_ns())  # one clock read per frame
        if stamp_ns is None:
            self.frames_before_bus_time += 1
            return None
        with self.stats_lock:
            frame = self.accountant.account(msg.arbitration_id, bytes(msg.data), stamp_ns / 1e9,
                                            extended=msg.is_extended_id, remote=msg.is_remote_frame)
        return None if frame is None else (frame, stamp_ns)
