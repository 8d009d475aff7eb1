"""Every received frame decoded and counted: per sending module (rate, age, errors, heartbeat) and for the bus.

:class:`FrameAccountant` knows from the DBC who sends what: a monitor per
module but ours (`GNC`), with the expected rate of all its frames and a stale
limit of :data:`.monitor.STALE_CYCLES` cycles of its fastest data frame (of
its heartbeat, for a module that sends only that). A frame is counted where
it belongs: an unknown or extended id on the bus; a frame that fails to
decode (wrong length, a value out of range) as its sender's error, or as an
error of our own ids; a frame with our own ids (another GNC computer, a
corrupted echo) with its CRC checked (:mod:`.command_frames`); a heartbeat as
its module's; any other frame as its module's, and handed back to be
published (not the simulator's BusTime, `CLOCK`'s, which carries the time).
"""

from __future__ import annotations

import math

from .command_frames import checksum_bytes_by_id, checksum_ok
from .dbc import CanCodec, DecodedFrame
from .errors import FrameLengthError, SignalRangeError, UnknownFrameError
from .monitor import STALE_CYCLES, BusMonitor, ModuleHealth, ModuleMonitor

__all__ = ["FrameAccountant", "SELF_MODULE", "CLOCK_MODULE", "HEARTBEAT_PREFIX", "BUS_TIME"]

SELF_MODULE = "GNC"
"""The DBC's name for this computer (the sender of the command frames and of its heartbeat)."""
CLOCK_MODULE = "CLOCK"
"""The simulator's clock (BusTime frames): a module only when the bridge stamps with the bus time."""
HEARTBEAT_PREFIX = "Heartbeat_"
BUS_TIME = "BusTime"


class FrameAccountant:
    """Decode and count frames (one thread at a time: the caller's lock, as the diagnostics read the counts too).

    `with_clock`: the simulator's CLOCK is a monitored module (the bridge stamps with its bus time).
    """

    def __init__(self, codec: CanCodec, *, with_clock: bool) -> None:
        self.codec = codec
        self.bus = BusMonitor()
        self.sender_of = {codec.frame_id(name): codec.sender(name) for name in codec.message_names}
        self.checksummed = checksum_bytes_by_id(codec)  # frame id -> its CRC byte, for our own ids seen on the bus
        rate: dict[str, float] = {}
        fastest: dict[str, float] = {}
        for name in codec.message_names:
            sender, cycle = codec.sender(name), codec.cycle_time_s(name)
            if sender == SELF_MODULE or (sender == CLOCK_MODULE and not with_clock):
                continue
            rate[sender] = rate.get(sender, 0.0) + (1.0 / cycle if math.isfinite(cycle) else 0.0)
            if not name.startswith(HEARTBEAT_PREFIX):
                fastest[sender] = min(fastest.get(sender, math.inf), cycle)
        self.data_modules = set(fastest)
        self.modules = {
            name: ModuleMonitor(name, rate[name], STALE_CYCLES * fastest[name] if name in fastest
                                else STALE_CYCLES * codec.cycle_time_s(f"{HEARTBEAT_PREFIX}{name}"))
            for name in sorted(rate)
        }

    def healths(self, now_s: float) -> list[ModuleHealth]:
        """Each module's health at `now_s`, in name order."""
        return [module.health(now_s) for module in self.modules.values()]

    def bus_counts(self) -> dict[str, int]:
        """The bus's counts for its diagnostics: frames, unknown ids, frames with our own ids and their errors (in
        total and by kind)."""
        b = self.bus
        return dict(frames=b.frames, unknown_ids=b.unknown_ids, own_id_frames=b.own_id_frames,
                    own_id_errors=sum(b.own_id_errors.values()),
                    **{f"own_id_errors_{k}": v for k, v in sorted(b.own_id_errors.items())})

    def error_frame(self) -> None:
        """An error frame: counted among the bus's frames (the link counts what it says)."""
        self.bus.frames += 1

    def account(self, frame_id: int, data: bytes, now_s: float, *, extended: bool = False,
                remote: bool = False) -> DecodedFrame | None:
        """Decode and count one (non-error) frame received at `now_s`; the sensor frame to publish, or None."""
        monitor = self.bus
        monitor.frames += 1
        if extended or remote:
            monitor.unknown_ids += 1
            return None
        sender = self.sender_of.get(frame_id, "")
        try:
            frame = self.codec.decode(frame_id, data)
        except UnknownFrameError:
            monitor.unknown_ids += 1
            return None
        except (FrameLengthError, SignalRangeError) as exc:
            kind = "wrong_dlc" if isinstance(exc, FrameLengthError) else "out_of_range"
            if sender == SELF_MODULE:
                monitor.own_id_errors[kind] += 1
            elif (module := self.modules.get(sender)) is not None:
                module.error(kind)
            return None
        if frame.sender == SELF_MODULE:  # our ids from elsewhere (another GNC computer, a corrupted echo)
            monitor.own_id_frames += 1
            checksum_byte = self.checksummed.get(frame_id)
            if checksum_byte is not None and not checksum_ok(frame_id, data, checksum_byte):
                monitor.own_id_errors["bad_checksum"] += 1
            return None
        module = self.modules.get(frame.sender)
        if module is None:
            return None
        if frame.name.startswith(HEARTBEAT_PREFIX):
            module.heartbeat(int(frame.signals["counter"]), now_s, data_module=module.name in self.data_modules)
            return None
        module.frame(now_s)
        return None if frame.name == BUS_TIME else frame
