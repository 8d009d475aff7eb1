"""The boat's CAN database (DBC, through cantools) as an encoder and a checking decoder.

Every frame on the bus goes through here: nothing is packed by hand. Decoding
checks the frame id, the data length and each signal's range, and raises a
specific error for each; the bridge counts those errors per module and never
publishes such a frame.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import cast

import cantools
import cantools.database
import cantools.database.errors

from .errors import DatabaseError, FrameEncodeError, FrameLengthError, SignalRangeError, UnknownFrameError

__all__ = ["CanCodec", "DecodedFrame", "default_dbc_path"]


def default_dbc_path() -> Path:
    """The DBC shipped with this package (data/atlantis.dbc)."""
    return Path(str(resources.files("atlantis_can_bridge") / "data" / "atlantis.dbc"))


@dataclass(frozen=True)
class DecodedFrame:
    """One decoded frame: message name, sending module, signals in physical units (read-only)."""

    name: str
    frame_id: int
    sender: str
    signals: Mapping[str, float]


class CanCodec:
    """Encode and decode the frames of one DBC file."""

    def __init__(self, path: str | os.PathLike[str] | None = None) -> None:
        self.path = Path(path) if path is not None else default_dbc_path()
        try:
            db = cantools.database.load_file(str(self.path), database_format="dbc")
        except (OSError, cantools.database.errors.UnsupportedDatabaseFormatError, ValueError) as exc:
            raise DatabaseError(f"{self.path}: cannot load the CAN database: {exc}") from exc
        if not isinstance(db, cantools.database.can.Database):
            raise DatabaseError(f"{self.path}: expected a CAN database; found {type(db).__name__}")
        self.db = db
        self._by_name = {m.name: m for m in self.db.messages}
        self._ranges = {
            (m.name, s.name): (-math.inf if s.minimum is None else float(s.minimum),
                               math.inf if s.maximum is None else float(s.maximum))
            for m in self.db.messages for s in m.signals
        }
        # Per frame id, what decode() checks (length, each signal's range), worked out once; and the last frame
        # decoded with its data: a frame that repeats (the same BusTime checked twice, a still rudder) is not
        # decoded again. The frame is frozen and its signals read-only, so handing it out twice is safe.
        self._decoding = {m.frame_id: _Decoding(m) for m in self.db.messages}
        self._last: dict[int, tuple[bytes, DecodedFrame]] = {}

    @property
    def message_names(self) -> tuple[str, ...]:
        return tuple(self._by_name)

    def frame_id(self, name: str) -> int:
        return int(self._message(name).frame_id)

    def sender(self, name: str) -> str:
        senders = self._message(name).senders
        return str(senders[0]) if senders else ""

    def cycle_time_s(self, name: str) -> float:
        """The DBC's GenMsgCycleTime in seconds (inf when it has none)."""
        cycle_ms = self._message(name).cycle_time
        return cycle_ms / 1000.0 if cycle_ms else math.inf

    def signal_range(self, name: str, signal: str) -> tuple[float, float]:
        """(min, max) of a signal in physical units, from the DBC (+-inf where it gives none)."""
        try:
            return self._ranges[(name, signal)]
        except KeyError:
            self._message(name)  # UnknownFrameError for an unknown message
            raise UnknownFrameError(f"message {name} has no signal {signal!r}") from None

    def saturate(self, name: str, values: Mapping[str, float]) -> dict[str, float]:
        """`values` clipped to each signal's DBC range, as a sensor saturates at the end of its scale."""
        out = {}
        for key, value in values.items():
            low, high = self.signal_range(name, key)
            out[key] = min(high, max(low, float(value)))
        return out

    def encode(self, name: str, values: Mapping[str, float]) -> tuple[int, bytes]:
        """(frame id, data) of message `name`; FrameEncodeError for bad values."""
        message = self._message(name)
        try:
            numbers = {key: float(value) for key, value in values.items()}
        except (TypeError, ValueError) as exc:
            raise FrameEncodeError(f"{name}: signal values must be numbers; found {dict(values)}") from exc
        for key, value in numbers.items():
            if not math.isfinite(value):
                raise FrameEncodeError(f"{name}.{key} must be finite; found {value}")
        try:
            data = message.encode(numbers, scaling=True, strict=True)
        except (cantools.database.EncodeError, KeyError, ValueError) as exc:
            raise FrameEncodeError(f"{name}: cannot encode {dict(values)}: {exc}") from exc
        return int(message.frame_id), bytes(data)

    def decode(self, frame_id: int, data: bytes) -> DecodedFrame:
        """Decode and check one frame.

        Raises
        ------
        UnknownFrameError, FrameLengthError, SignalRangeError
        """
        data = bytes(data)
        last = self._last.get(frame_id)
        if last is not None and last[0] == data:
            return last[1]
        decoding = self._decoding.get(frame_id)
        if decoding is None:
            raise UnknownFrameError(f"frame id 0x{frame_id:03X} is not in {self.path.name}")
        message = decoding.message
        if len(data) != decoding.length:
            raise FrameLengthError(f"{message.name} (0x{frame_id:03X}) must have {message.length} data bytes; found {len(data)}")
        decoded = message.decode(data, decode_choices=False, scaling=True)
        signals: dict[str, float] = {k: float(v) for k, v in cast(Mapping[str, float], decoded).items()}
        for name, low, high, unit in decoding.checks:
            value = signals[name]
            if (low is not None and value < low) or (high is not None and value > high):
                raise SignalRangeError(f"{message.name}.{name} = {value:g} is outside [{low}, {high}] {unit}")
        frame = DecodedFrame(message.name, int(frame_id), decoding.sender, MappingProxyType(signals))
        self._last[frame_id] = (data, frame)
        return frame

    def _message(self, name: str) -> cantools.database.Message:
        try:
            return self._by_name[name]
        except KeyError as exc:
            raise UnknownFrameError(f"message {name!r} is not in {self.path.name}") from exc


class _Decoding:
    """What decoding one DBC message checks: its length and the signals that have a range."""

    __slots__ = ("message", "length", "sender", "checks")

    def __init__(self, message: cantools.database.Message) -> None:
        self.message = message
        self.length = message.length
        self.sender = message.senders[0] if message.senders else ""
        self.checks = tuple((s.name, s.minimum, s.maximum, s.unit or "") for s in message.signals
                            if s.minimum is not None or s.maximum is not None)
