"""Exceptions of the atlantis_gnc core.

Every error says what was expected and what was found. They subclass the
built-in exception that a caller would otherwise catch (ValueError, OSError).
"""

from __future__ import annotations

__all__ = [
    "AtlantisGncError",
    "ShapeError",
    "NonFiniteError",
    "ModelFileError",
    "FileTooLargeError",
    "SampleTimeError",
    "SpeedFloorError",
    "WeightsError",
    "RateLimitError",
    "IdentificationError",
    "InsufficientDataError",
    "RankDeficientError",
    "OrderError",
    "DesignError",
    "GeometryError",
    "BagError",
    "BagCorruptError",
    "MissingTopicError",
    "MessageDefinitionError",
]


class AtlantisGncError(Exception):
    """Base of every error raised by atlantis_gnc."""


class ShapeError(AtlantisGncError, ValueError):
    """An array does not have the shape the computation needs."""


class NonFiniteError(AtlantisGncError, ValueError):
    """An array holds NaN or infinite values where finite ones are needed."""


class ModelFileError(AtlantisGncError, ValueError):
    """A model or controller file cannot be read, or fails its checks on load.

    Every file error below derives from it: the nodes and tools catch this one.
    """


class FileTooLargeError(ModelFileError):
    """A file larger than the size limit, refused before it is parsed."""


class SampleTimeError(ModelFileError):
    """A model or controller whose sample time is not the GNC period."""


class SpeedFloorError(ModelFileError):
    """A speed floor of the normalization that is not a finite positive speed."""


class WeightsError(ModelFileError):
    """A controller file's Bryson weights that are not what the design needs."""


class RateLimitError(ModelFileError):
    """A rudder-rate limit that is not positive, or beyond the actuator's."""


class IdentificationError(AtlantisGncError, ValueError):
    """OKID or ERA cannot produce a model from the data given."""


class InsufficientDataError(IdentificationError):
    """Too few samples for the observer order or the Hankel matrix asked for."""


class RankDeficientError(IdentificationError):
    """The regressor is rank deficient: the input does not excite the system."""


class OrderError(IdentificationError):
    """A model order that the Hankel matrix cannot support."""


class DesignError(AtlantisGncError, ValueError):
    """A controller cannot be designed from the model and weights given."""


class GeometryError(AtlantisGncError, ValueError):
    """A line or position that guidance cannot use (degenerate line, bad coordinates)."""


class BagError(AtlantisGncError, ValueError):
    """A bag that cannot be read, lacks a topic, or holds too little usable data."""


class BagCorruptError(BagError):
    """A bag whose metadata or storage file is damaged (truncated, flipped bytes, not YAML, missing)."""


class MissingTopicError(BagError):
    """A bag without a topic the tool needs, or with no message on it."""



class MessageDefinitionError(AtlantisGncError, LookupError):
    """A ROS message type whose .msg definition (or a dependency's) cannot be found or read."""
