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
    "IdentificationError",
    "InsufficientDataError",
    "RankDeficientError",
    "OrderError",
    "DesignError",
    "GeometryError",
    "BagError",
]


class AtlantisGncError(Exception):
    """Base of every error raised by atlantis_gnc."""


class ShapeError(AtlantisGncError, ValueError):
    """An array does not have the shape the computation needs."""


class NonFiniteError(AtlantisGncError, ValueError):
    """An array holds NaN or infinite values where finite ones are needed."""


class ModelFileError(AtlantisGncError, ValueError):
    """A model or controller file cannot be read, or fails its checks on load."""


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
