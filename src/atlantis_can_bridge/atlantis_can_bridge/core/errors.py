"""Exceptions of the CAN bridge core; every one names the frame and what was wrong."""

from __future__ import annotations

__all__ = ["CanBridgeError", "DatabaseError", "UnknownFrameError", "FrameLengthError", "SignalRangeError", "FrameEncodeError", "BusConfigurationError"]


class CanBridgeError(Exception):
    """Base of every error raised by atlantis_can_bridge."""


class DatabaseError(CanBridgeError, OSError):
    """The DBC file cannot be read or parsed."""


class UnknownFrameError(CanBridgeError, ValueError):
    """A frame id that the database does not describe."""


class FrameLengthError(CanBridgeError, ValueError):
    """A frame whose data length (DLC) differs from the database's."""


class SignalRangeError(CanBridgeError, ValueError):
    """A decoded signal outside the range the database gives it."""


class FrameEncodeError(CanBridgeError, ValueError):
    """Values that cannot be encoded (missing signal, out of range, not finite)."""


class BusConfigurationError(CanBridgeError, ValueError):
    """A python-can interface, channel or bitrate that cannot be used."""
