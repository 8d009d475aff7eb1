"""What each standard view shows: the IMU's numbers, the map frame's origin, a fix's covariance, the path's poses and
the markers' shapes, sizes and colours.

Pure, no rclpy: the ``standard_views`` node copies these values into
sensor_msgs/Imu, nav_msgs/Path and visualization_msgs/MarkerArray field by
field. Positions are (east, north) m in the ``map`` frame (:mod:`.views`);
a marker's sizes scale with the boat's length, so the picture reads the same
for any boat.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..common import GeometryError, ShapeError
from ..navigation import GeoLine
from .views import ImuCovariances, MapFrame, OdometryView, Quaternion, imu_covariances, line_path, yaw_quaternion

__all__ = [
    "ViewNoise",
    "ImuView",
    "imu_view",
    "fix_covariance",
    "map_frame_at_start",
    "MapPose",
    "path_poses",
    "markers_due",
    "Rgba",
    "MarkerKind",
    "MarkerView",
    "marker_views",
    "MISSION_COLOR",
    "ACTIVE_LINE_COLOR",
    "TRACK_COLOR",
    "BOAT_COLOR",
]

@dataclass(frozen=True)
class Rgba:
    """A colour, each channel in [0, 1] (std_msgs/ColorRGBA's order)."""

    r: float
    g: float
    b: float
    a: float = 1.0

    def __post_init__(self) -> None:
        channels = (self.r, self.g, self.b, self.a)
        if not all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in channels):
            raise ShapeError(f"colour channels must be in [0, 1]; found {channels!r}")


MISSION_COLOR = Rgba(0.5, 0.5, 0.5, 0.8)
"""The mission's lines: grey, a little transparent under the active one."""
ACTIVE_LINE_COLOR = Rgba(0.0, 0.8, 0.0)
"""The active line: green."""
TRACK_COLOR = Rgba(0.1, 0.4, 1.0)
"""The track so far: blue."""
BOAT_COLOR = Rgba(1.0, 0.2, 0.2)
"""The boat's arrow: red."""

MISSION_WIDTH_PER_LENGTH = 0.1
ACTIVE_LINE_WIDTH_PER_LENGTH = 0.2
TRACK_WIDTH_PER_LENGTH = 0.05
BOAT_BEAM_PER_LENGTH = 0.4
"""Line widths and the boat arrow's beam and height, as fractions of the boat's length."""


@dataclass(frozen=True)
class ViewNoise:
    """The standard deviations the views report, SI: the heading sensor's (`heading_std_rad`,
    `yaw_rate_std_rad_s`), the unmeasured roll and pitch (`roll_pitch_std_rad`, `roll_pitch_rate_std_rad_s`), the
    GPS velocity's per axis (`velocity_std_mps`) and the position of a fix without a covariance (`position_std_m`).

    Raises ShapeError for a value that is not finite and >= 0.
    """

    heading_std_rad: float
    yaw_rate_std_rad_s: float
    roll_pitch_std_rad: float
    roll_pitch_rate_std_rad_s: float
    velocity_std_mps: float
    position_std_m: float

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ShapeError(f"{name} must be a finite standard deviation >= 0; found {value!r}")

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> ViewNoise:
        """The standard_views node's parameter values (ROS units: degrees) in SI.

        Raises ValueError naming a missing parameter, ShapeError for a bad value.
        """
        p = parameters
        try:
            return cls(heading_std_rad=math.radians(p["heading_std_deg"]),
                       yaw_rate_std_rad_s=math.radians(p["yaw_rate_std_deg_s"]),
                       roll_pitch_std_rad=math.radians(p["roll_pitch_std_deg"]),
                       roll_pitch_rate_std_rad_s=math.radians(p["roll_pitch_rate_std_deg_s"]),
                       velocity_std_mps=p["velocity_std_mps"], position_std_m=p["position_std_m"])
        except KeyError as exc:
            raise ValueError(f"the views' parameters have no {exc.args[0]}; they have {sorted(p)}") from None


@dataclass(frozen=True)
class ImuView:
    """A sensor_msgs/Imu's numbers from one heading sample: orientation, yaw rate (angular velocity z; x, y 0),
    the three covariances."""

    orientation: Quaternion
    yaw_rate_rad_s: float
    covariances: ImuCovariances


def imu_view(yaw_rad: float, yaw_rate_rad_s: float, noise: ViewNoise) -> ImuView:
    """The IMU view of a heading sample (ENU yaw, rad; yaw rate, rad/s): :func:`.views.yaw_quaternion` and
    :func:`.views.imu_covariances` of `noise`.

    Raises GeometryError for a non-finite yaw or rate (the sample is not shown).
    """
    if not (math.isfinite(yaw_rad) and math.isfinite(yaw_rate_rad_s)):
        raise GeometryError(f"non-finite yaw {yaw_rad!r} or rate {yaw_rate_rad_s!r}")
    covariances = imu_covariances(heading_std_rad=noise.heading_std_rad, yaw_rate_std_rad_s=noise.yaw_rate_std_rad_s,
                                  roll_pitch_std_rad=noise.roll_pitch_std_rad,
                                  roll_pitch_rate_std_rad_s=noise.roll_pitch_rate_std_rad_s)
    return ImuView(yaw_quaternion(yaw_rad), yaw_rate_rad_s, covariances)


def fix_covariance(covariance_m2: Sequence[float] | None, *, position_std_m: float) -> tuple[float, ...]:
    """A fix's 3x3 ENU position covariance, m^2, row-major (9 numbers): its own, copied, or for a fix that carries
    none (None) `position_std_m`^2 east and north and 4 times that up (a GPS's vertical error is about twice its
    horizontal one). The values are checked where they are used (:func:`.views.odometry_view`)."""
    if covariance_m2 is not None:
        return tuple(float(v) for v in covariance_m2)
    var = position_std_m**2
    return (var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var)


def map_frame_at_start(origin_deg: Sequence[float], lines: Iterable[GeoLine]) -> MapFrame | None:
    """The map frame at start: at `origin_deg` ([lat_deg, lon_deg]), or for [0.0] at the start of the line with the
    lowest id, or None (no lines: the first good fix sets it).

    Raises ShapeError for an origin that is neither two numbers nor [0.0], GeometryError for bad coordinates.
    """
    origin = [float(v) for v in origin_deg]
    if origin != [0.0]:
        if len(origin) != 2:
            raise ShapeError(f"parameter origin must be [lat_deg, lon_deg] or [0.0]; found {origin}")
        return MapFrame(*origin)
    first = min(lines, key=lambda line: line.line_id, default=None)
    return None if first is None else MapFrame(first.start_latitude_deg, first.start_longitude_deg)


@dataclass(frozen=True)
class MapPose:
    """A pose in the map frame: (east, north) m (z 0) and an orientation (a nav_msgs/Path pose, the boat arrow's)."""

    east_m: float
    north_m: float
    orientation: Quaternion


def path_poses(line: GeoLine, frame: MapFrame) -> tuple[MapPose, ...]:
    """The active line's path: its start A and end B in the map frame, each oriented along A -> B."""
    geometry = line_path(line, frame)
    q = yaw_quaternion(geometry.yaw_rad)
    return tuple(MapPose(east, north, q) for east, north in geometry.points_m)


def markers_due(stamp_ns: int, last_ns: int | None, period_ns: int) -> bool:
    """Whether the markers go out with the odometry of `stamp_ns`: the first time, once `period_ns` of fix time has
    passed since they last went (`last_ns`), and after the clock went back (a restarted simulation)."""
    return last_ns is None or stamp_ns - last_ns >= period_ns or stamp_ns < last_ns


class MarkerKind(enum.Enum):
    """The shapes the markers use (visualization_msgs/Marker's types of the same names)."""

    LINE_LIST = "line_list"
    LINE_STRIP = "line_strip"
    ARROW = "arrow"


@dataclass(frozen=True)
class MarkerView:
    """One visualization_msgs/Marker's numbers (id 0 in its namespace `ns`, added, kept forever).

    `scale_m` is (x, y, z): a line's width in x (y, z 0); an arrow's length,
    beam and height. `points_m` are the (east, north) m of a line list or
    strip (z 0); `pose` places an arrow (None: at the map's origin, unrotated).
    """

    ns: str
    kind: MarkerKind
    color: Rgba
    scale_m: tuple[float, float, float]
    points_m: tuple[tuple[float, float], ...] = ()
    pose: MapPose | None = None


def marker_views(*, lines: Iterable[GeoLine], active_line_id: int, frame: MapFrame,
                 track_points_m: Sequence[tuple[float, float]], boat: OdometryView | None,
                 boat_length_m: float) -> tuple[MarkerView, ...]:
    """The markers of the scene, in drawing order: the mission's lines (a line list, each A -> B, in the order of
    `lines`); the active line, if it is one of them; the track so far, once it has two points; the boat (an arrow at
    the last odometry's pose), once there is one. Sizes are fractions of `boat_length_m`.

    Raises GeometryError for a line whose ends the frame cannot place.
    """
    lines = list(lines)
    mission_points = tuple(point for line in lines for point in line_path(line, frame).points_m)
    markers = [MarkerView("mission", MarkerKind.LINE_LIST, MISSION_COLOR,
                          (MISSION_WIDTH_PER_LENGTH * boat_length_m, 0.0, 0.0), mission_points)]
    active = next((line for line in lines if line.line_id == active_line_id), None)
    if active is not None:
        markers.append(MarkerView("active_line", MarkerKind.LINE_STRIP, ACTIVE_LINE_COLOR,
                                  (ACTIVE_LINE_WIDTH_PER_LENGTH * boat_length_m, 0.0, 0.0),
                                  line_path(active, frame).points_m))
    if len(track_points_m) >= 2:  # a strip of one point is not a line
        markers.append(MarkerView("track", MarkerKind.LINE_STRIP, TRACK_COLOR,
                                  (TRACK_WIDTH_PER_LENGTH * boat_length_m, 0.0, 0.0), tuple(track_points_m)))
    if boat is not None:
        beam = BOAT_BEAM_PER_LENGTH * boat_length_m
        markers.append(MarkerView("boat", MarkerKind.ARROW, BOAT_COLOR, (boat_length_m, beam, beam),
                                  pose=MapPose(boat.east_m, boat.north_m, boat.orientation)))
    return tuple(markers)
