"""A mission request checked completely before it replaces the active one.

Guidance computes every error in the ENU tangent plane anchored at the active
line's start A (:mod:`.geodesy`, :class:`.guidance.GeoLine`), and a turn onto
the next line in that line's plane from where the boat is (near the end of
the previous line). The plane serves a limited distance from its anchor;
measured against WGS-84 geodesics (geographiclib) at 36.8 and 60 deg
latitude, for a point at distance s from A:

- cross-track of a point on the geodesic A -> B: below 0.01 mm at 20 km
  (the line is a normal section through A; it projects to a straight line);
- along-track and line length: short by about s^3 / (6 R^2): 4.1 mm at
  10 km, 33 mm at 20 km, 4.1 m at 100 km;
- the local north at the boat (the heading sensor's and the GPS velocity's
  frame) is turned from A's by the meridian convergence, about
  (s / R) sin(azimuth) tan(latitude): 1.2 mrad at 10 km and 36.8 deg
  (2.7 mrad at 60 deg), a bias of psi that a dead-reckoned cross-track
  turns into 2.3 mm/s of drift at 2 m/s.

:data:`MAX_LINE_LENGTH_M` (10 km) keeps the along-track error under half a
centimetre and the course bias near a milliradian at mid latitudes; the same
bound applies to the gap from one line's end to the next line's start (the
turn is computed in the next line's plane). Lines shorter than
:data:`~.guidance.MIN_LINE_LENGTH_M` (1 m) have no direction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..common import GeometryError
from .guidance import MIN_LINE_LENGTH_M, GeoLine, Mission

__all__ = ["MissionError", "MAX_LINE_LENGTH_M", "MAX_LINES", "check_mission", "RequestedLine", "requested_lines",
           "MissionReply"]

MAX_LINE_LENGTH_M = 10_000.0
"""Longest line (and gap between consecutive lines) the tangent-plane model serves, m: see the module docstring."""

MAX_LINES = 1000
"""Default limit on the lines of one mission."""

_UINT32_MAX = 2 ** 32 - 1
_MEAN_EARTH_RADIUS_M = 6_371_008.8


class MissionError(GeometryError):
    """A mission request that guidance refuses; the message says which line and why."""


def _rough_distance_m(lat_a: np.ndarray, lon_a: np.ndarray, lat_b: np.ndarray, lon_b: np.ndarray) -> np.ndarray:
    """Haversine distances on the mean sphere, m (within 0.5 % of WGS-84: a pre-check only)."""
    pa, pb = np.radians(lat_a), np.radians(lat_b)
    dl = np.radians(lon_b - lon_a)
    h = np.sin((pb - pa) / 2) ** 2 + np.cos(pa) * np.cos(pb) * np.sin(dl / 2) ** 2
    distance: np.ndarray = 2 * _MEAN_EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0)))
    return distance


def check_mission(
    lines: Sequence[Sequence[float]],
    *,
    loop: bool = False,
    max_lines: int = MAX_LINES,
    max_line_length_m: float = MAX_LINE_LENGTH_M,
) -> tuple[GeoLine, ...]:
    """Check a mission request and build its lines.

    Parameters
    ----------
    lines : sequence of (id, lat_a_deg, lon_a_deg, lat_b_deg, lon_b_deg), length n
    loop : the mission starts again after its last line (the gap back to the first is checked too)
    max_lines : most lines accepted
    max_line_length_m : longest line and longest gap from a line's end to the next line's start, m

    Returns
    -------
    tuple of GeoLine, length n

    Raises
    ------
    MissionError
        No lines or more than `max_lines` (checked before anything else, so a
        huge request costs nothing more); an id that is not a unique uint32;
        a non-finite or out-of-range coordinate (latitude [-90, 90], longitude
        [-180, 180] deg); a line shorter than 1 m or longer than
        `max_line_length_m`; a gap between lines longer than it.
    """
    if not (math.isfinite(max_line_length_m) and max_line_length_m >= MIN_LINE_LENGTH_M):
        raise MissionError(f"max_line_length_m must be at least {MIN_LINE_LENGTH_M} m; found {max_line_length_m!r}")
    n = len(lines)
    if n == 0:
        raise MissionError("a mission needs at least one line; found none")
    if n > max_lines:
        raise MissionError(f"a mission may have at most {max_lines} lines; found {n}")
    try:
        table = np.array([[float(v) for v in line] for line in lines], dtype=float)
    except (TypeError, ValueError) as exc:
        raise MissionError(f"each line needs 5 numbers (id, lat_a, lon_a, lat_b, lon_b): {exc}") from exc
    if table.shape != (n, 5):
        raise MissionError(f"each line needs 5 numbers (id, lat_a, lon_a, lat_b, lon_b); found shape {table.shape}")
    ids = table[:, 0]
    bad_id = ~(np.isfinite(ids) & (ids == np.round(ids)) & (ids >= 0) & (ids <= _UINT32_MAX))
    if bad_id.any():
        i = int(np.argmax(bad_id))
        raise MissionError(f"line {i + 1} of the request: the id must be an integer in [0, {_UINT32_MAX}]; found {float(ids[i])!r}")
    unique, counts = np.unique(ids, return_counts=True)
    if (counts > 1).any():
        raise MissionError(f"line ids must be unique within a mission; id {int(unique[np.argmax(counts > 1)])} "
                           f"appears {int(counts.max())} times")
    coords = table[:, 1:]
    finite = np.isfinite(coords).all(axis=1)
    in_range = finite & (np.abs(coords[:, [0, 2]]) <= 90.0).all(axis=1) & (np.abs(coords[:, [1, 3]]) <= 180.0).all(axis=1)
    if not in_range.all():
        i = int(np.argmin(in_range))
        raise MissionError(f"line {int(ids[i])}: coordinates must be finite, latitudes in [-90, 90] and longitudes in "
                           f"[-180, 180] deg; found A ({coords[i, 0]:g}, {coords[i, 1]:g}), B ({coords[i, 2]:g}, {coords[i, 3]:g})")
    limit = f"{max_line_length_m / 1000:g} km, the distance the line's tangent plane serves to centimetres"
    # a cheap spherical pre-check refuses the grossly long before any exact plane is built
    rough = _rough_distance_m(coords[:, 0], coords[:, 1], coords[:, 2], coords[:, 3])
    too_long = rough > 1.01 * max_line_length_m
    if too_long.any():
        i = int(np.argmax(too_long))
        raise MissionError(f"line {int(ids[i])} is {rough[i] / 1000:.1f} km long; the longest accepted is {limit}")
    built: list[GeoLine] = []
    for i in range(n):
        try:
            line = GeoLine(int(ids[i]), *(float(v) for v in coords[i]))
        except GeometryError as exc:
            raise MissionError(str(exc)) from exc
        if line.length_m > max_line_length_m:
            raise MissionError(f"line {line.line_id} is {line.length_m / 1000:.3f} km long; the longest accepted is {limit}")
        built.append(line)
    pairs = list(zip(built[:-1], built[1:], strict=True))
    if loop and n > 1:
        pairs.append((built[-1], built[0]))
    for a, b in pairs:
        east, north, _ = b.plane.to_enu(a.end_latitude_deg, a.end_longitude_deg)
        gap = math.hypot(east, north)
        if gap > max_line_length_m:
            raise MissionError(f"line {b.line_id} starts {gap / 1000:.3f} km from the end of line {a.line_id}; the turn "
                               f"between them is computed in line {b.line_id}'s plane, which serves {limit}")
    return tuple(built)


class RequestedLine(Protocol):
    """One line of a mission request as SetMission carries it (atlantis_msgs/Line's fields, deg); read, never kept."""

    @property
    def id(self) -> int: ...

    @property
    def start_latitude_deg(self) -> float: ...

    @property
    def start_longitude_deg(self) -> float: ...

    @property
    def end_latitude_deg(self) -> float: ...

    @property
    def end_longitude_deg(self) -> float: ...


def requested_lines(lines: Sequence[RequestedLine]) -> list[tuple[int, float, float, float, float]]:
    """A request's lines as :func:`check_mission` reads them: (id, lat_a, lon_a, lat_b, lon_b) per line, in order.

    The values are copied as sent; :func:`check_mission` checks them.
    """
    return [(line.id, line.start_latitude_deg, line.start_longitude_deg, line.end_latitude_deg, line.end_longitude_deg)
            for line in lines]


@dataclass(frozen=True)
class MissionReply:
    """SetMission's answer: `accepted` and `message` as its response carries them; `mission` the one built (None: refused).

    Build it with :meth:`refusal` or :meth:`acceptance`, which word the message.
    """

    accepted: bool
    message: str
    mission: Mission | None = None

    @classmethod
    def refusal(cls, error: MissionError) -> MissionReply:
        """The answer to a request :func:`check_mission` refused: "mission refused: <why>"."""
        return cls(accepted=False, message=f"mission refused: {error}")

    @classmethod
    def acceptance(cls, mission: Mission) -> MissionReply:
        """The answer to a request built into `mission`: its line count, its first id, when it takes effect."""
        return cls(accepted=True, mission=mission,
                   message=f"{len(mission.lines)} lines, first id {mission.lines[0].line_id}; active from the next GNC step")
