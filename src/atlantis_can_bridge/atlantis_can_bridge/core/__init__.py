"""The pure core of atlantis_can_bridge (cantools, python-can types; no rclpy)."""

from .dbc import CanCodec, DecodedFrame, default_dbc_path
from .errors import (
    CanBridgeError,
    DatabaseError,
    FrameEncodeError,
    FrameLengthError,
    SignalRangeError,
    UnknownFrameError,
)

__all__ = [
    "CanCodec",
    "DecodedFrame",
    "default_dbc_path",
    "CanBridgeError",
    "DatabaseError",
    "FrameEncodeError",
    "FrameLengthError",
    "SignalRangeError",
    "UnknownFrameError",
]
