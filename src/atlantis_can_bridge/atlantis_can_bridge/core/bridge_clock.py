"""The bridge's time and stamps: which clock a frame and a command are judged by, and what the bridge stamps.

Frames are stamped (`stamp_source`) with their receive time on the wall clock
(`receive_time`), or with the bus time of the last BusTime frame
(`bus_time`: the simulator's clock, so stamps do not depend on the machine's
load); `auto` is `bus_time` on sim time, else `receive_time`. A reading of the
clocks at one event is a :class:`BridgeTime`; :class:`StampPolicy` turns it
into

- the bridge's time `now_s` (the bus time when frames carry it and one has
  come, else the node's clock), by which commands are judged;
- whether the clock has started (the first BusTime frame with bus-time
  stamps; the first /clock on other sim-time runs; at once on the wall clock);
- the stamp of a frame the bridge sends on its own (`own_stamp_ns`): its send
  time, on bus time the last BusTime plus half the BusTime cycle, so it is
  never a fix's stamp and the simulator never takes it for a fix's answer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .accounting import BUS_TIME
from .dbc import CanCodec
from .errors import FrameLengthError, SignalRangeError

__all__ = ["STAMP_SOURCES", "BridgeTime", "StampPolicy", "uses_bus_time", "own_stamp_offset_ns", "bus_time_id",
           "decode_bus_time_ns", "receive_stamp_ns"]

STAMP_SOURCES = ("auto", "receive_time", "bus_time")
"""The values of the `stamp_source` parameter."""


def uses_bus_time(stamp_source: str, *, use_sim_time: bool) -> bool:
    """True when frames are stamped with the bus time; ValueError for an unknown `stamp_source`."""
    if stamp_source not in STAMP_SOURCES:
        raise ValueError(f"parameter stamp_source must be one of {', '.join(STAMP_SOURCES)}; found {stamp_source!r}")
    return stamp_source == "bus_time" or (stamp_source == "auto" and use_sim_time)


def bus_time_id(codec: CanCodec) -> int:
    """The BusTime frame's id in `codec`'s DBC, -1 when it has none."""
    return codec.frame_id(BUS_TIME) if BUS_TIME in codec.message_names else -1


def own_stamp_offset_ns(codec: CanCodec) -> int:
    """Half the BusTime cycle, ns (0 without a BusTime frame or cycle): the bridge's own frames are stamped mid-step."""
    if bus_time_id(codec) < 0 or not math.isfinite(codec.cycle_time_s(BUS_TIME)):
        return 0
    return round(0.5 * codec.cycle_time_s(BUS_TIME) * 1e9)


def decode_bus_time_ns(codec: CanCodec, frame_id: int, data: bytes) -> int | None:
    """The bus time a BusTime frame carries, ns; None when it does not decode (counted by the accountant)."""
    try:
        time_ms = codec.decode(frame_id, data).signals["time_ms"]
    except (FrameLengthError, SignalRangeError):
        return None
    return int(time_ms) * 1_000_000


def receive_stamp_ns(timestamp_s: float, now_ns: int) -> int:
    """A frame's receive stamp: its driver timestamp (s, 0: none) in ns, else `now_ns`; ValueError when negative."""
    if not timestamp_s:
        return now_ns
    stamp_ns = round(timestamp_s * 1e9)
    if stamp_ns < 0:
        raise ValueError(f"frame timestamp must not be negative; found {timestamp_s!r} s")
    return stamp_ns


@dataclass(frozen=True)
class BridgeTime:
    """One reading of the bridge's clocks at an event.

    `clock_ns`: the node's clock (ROS time; on sim time 0 before the first /clock); `bus_time_ns`: the last
    BusTime frame's time, None before the first (or when frames are not stamped with it).
    """

    clock_ns: int
    bus_time_ns: int | None = None


@dataclass(frozen=True)
class StampPolicy:
    """How a :class:`BridgeTime` is read (module docstring): `bus_time_stamps` from :func:`uses_bus_time`,
    `use_sim_time` the node's, `own_stamp_offset_ns` from :func:`own_stamp_offset_ns`."""

    bus_time_stamps: bool
    use_sim_time: bool
    own_stamp_offset_ns: int = 0

    def _bus_ns(self, at: BridgeTime) -> int | None:
        return at.bus_time_ns if self.bus_time_stamps else None

    def now_s(self, at: BridgeTime) -> float:
        """The bridge's time, s: the bus time when frames are stamped with it (exact in lockstep), else the node's."""
        bus_ns = self._bus_ns(at)
        return (at.clock_ns if bus_ns is None else bus_ns) / 1e9

    def own_stamp_ns(self, at: BridgeTime) -> int:
        """The stamp of a frame the bridge sends on its own: its send time (mid-step on bus time), ns."""
        bus_ns = self._bus_ns(at)
        return at.clock_ns if bus_ns is None else bus_ns + self.own_stamp_offset_ns

    def started(self, at: BridgeTime) -> bool:
        """False before the first bus time (bus-time stamps) or the first /clock (other sim-time runs)."""
        if self.bus_time_stamps:
            return at.bus_time_ns is not None
        return not self.use_sim_time or at.clock_ns > 0
