"""The boat in the standard messages users' tools expect: IMU, odometry, path, markers (REP-103/105).

Pure conversions, no rclpy: the ``standard_views`` node only copies these
numbers into sensor_msgs/Imu, nav_msgs/Odometry, nav_msgs/Path and
visualization_msgs/MarkerArray.

Frames (REP-105): ``map`` is the local East-North-Up tangent plane whose
origin is the mission's first line start A (the plane guidance uses for that
line, :class:`~atlantis_gnc.core.navigation.geodesy.LocalTangentPlane`), x east, y
north, z up; ``base_link`` is the hull, x forward, y to port, z up. A yaw is
the REP-103 ENU yaw (0 = east, counter-clockwise positive), as in
atlantis_msgs/Heading.

Covariances are row-major: 3x3 as 9 numbers (sensor_msgs/Imu), 6x6 as 36
(nav_msgs/Odometry: x, y, z, rotation about x, y, z).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..common import GeometryError, ShapeError
from ..navigation import GeoLine, LocalTangentPlane

__all__ = [
    "Quaternion",
    "yaw_quaternion",
    "ImuCovariances",
    "imu_covariances",
    "body_velocity",
    "body_velocity_covariance",
    "MapFrame",
    "OdometryView",
    "odometry_view",
    "LinePath",
    "line_path",
    "TrackHistory",
    "StampedSamples",
    "MatchedFix",
    "FixMatcher",
    "mission_lines",
    "UNKNOWN_COVARIANCE",
]

UNKNOWN_COVARIANCE = -1.0
"""Element 0 of a sensor_msgs/Imu covariance when that quantity is not measured at all (the message's convention)."""


@dataclass(frozen=True)
class Quaternion:
    """A unit quaternion (x, y, z, w), geometry_msgs/Quaternion's order."""

    x: float
    y: float
    z: float
    w: float


def yaw_quaternion(yaw_rad: float) -> Quaternion:
    """The rotation by `yaw_rad` about z (roll and pitch 0): (0, 0, sin(yaw/2), cos(yaw/2)).

    Raises GeometryError for a non-finite yaw.
    """
    if not math.isfinite(yaw_rad):
        raise GeometryError(f"yaw must be finite; found {yaw_rad!r}")
    half = 0.5 * yaw_rad
    return Quaternion(0.0, 0.0, math.sin(half), math.cos(half))


def _diagonal(variances: Sequence[float]) -> tuple[float, ...]:
    n = len(variances)
    matrix = np.zeros((n, n))
    np.fill_diagonal(matrix, variances)
    return tuple(float(v) for v in matrix.ravel())


def _check_std(**stds: float) -> None:
    for name, value in stds.items():
        if not (math.isfinite(value) and value >= 0.0):
            raise ShapeError(f"{name} must be a finite standard deviation >= 0; found {value!r}")


@dataclass(frozen=True)
class ImuCovariances:
    """The three 3x3 covariances of a sensor_msgs/Imu, row-major (9 numbers each)."""

    orientation: tuple[float, ...]
    angular_velocity: tuple[float, ...]
    linear_acceleration: tuple[float, ...]


def imu_covariances(
    *, heading_std_rad: float, yaw_rate_std_rad_s: float, roll_pitch_std_rad: float, roll_pitch_rate_std_rad_s: float
) -> ImuCovariances:
    """Covariances of an IMU message built from the heading sensor alone.

    Orientation: yaw is measured (variance heading_std^2); roll and pitch are
    not, and are reported as 0 with `roll_pitch_std_rad` (how far a catamaran's
    hull leaves level), so the orientation is known in part and its element 0
    is not -1. Angular velocity: the yaw rate is measured, the roll and pitch
    rates are reported 0 with `roll_pitch_rate_std_rad_s`. Linear acceleration
    is not measured at all: element 0 is -1, the rest 0 (the message's rule).
    """
    _check_std(heading_std_rad=heading_std_rad, yaw_rate_std_rad_s=yaw_rate_std_rad_s,
               roll_pitch_std_rad=roll_pitch_std_rad, roll_pitch_rate_std_rad_s=roll_pitch_rate_std_rad_s)
    unknown = (UNKNOWN_COVARIANCE,) + (0.0,) * 8
    return ImuCovariances(
        orientation=_diagonal([roll_pitch_std_rad**2, roll_pitch_std_rad**2, heading_std_rad**2]),
        angular_velocity=_diagonal([roll_pitch_rate_std_rad_s**2, roll_pitch_rate_std_rad_s**2, yaw_rate_std_rad_s**2]),
        linear_acceleration=unknown,
    )


def _rotation(yaw_rad: float) -> np.ndarray:
    """R such that v_enu = R v_body (2x2)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


def body_velocity(velocity_east_mps: float, velocity_north_mps: float, yaw_rad: float) -> tuple[float, float]:
    """ENU ground velocity (m/s) rotated into base_link: (forward, to port) m/s, v_body = R(yaw)^T v_enu.

    Raises GeometryError for non-finite inputs.
    """
    values = (velocity_east_mps, velocity_north_mps, yaw_rad)
    if not all(math.isfinite(v) for v in values):
        raise GeometryError(f"velocity and yaw must be finite; found {values!r}")
    forward, port = _rotation(yaw_rad).T @ np.array([velocity_east_mps, velocity_north_mps])
    return float(forward), float(port)


def body_velocity_covariance(
    velocity_east_mps: float, velocity_north_mps: float, yaw_rad: float, *, velocity_std_mps: float, heading_std_rad: float
) -> np.ndarray:
    """2x2 covariance (m^2/s^2) of :func:`body_velocity` to first order.

    The GPS velocity error (isotropic, `velocity_std_mps` per axis) rotates
    unchanged; the heading error adds J J^T heading_std^2 with
    J = d v_body / d yaw = (port, -forward): a fast boat's sideways speed is as
    uncertain as its heading.
    """
    _check_std(velocity_std_mps=velocity_std_mps, heading_std_rad=heading_std_rad)
    forward, port = body_velocity(velocity_east_mps, velocity_north_mps, yaw_rad)
    jacobian = np.array([[port], [-forward]])
    covariance: np.ndarray = velocity_std_mps**2 * np.eye(2) + heading_std_rad**2 * (jacobian @ jacobian.T)
    return covariance


class MapFrame:
    """The ``map`` frame: ENU at an origin (deg), positions of fixes in it (m)."""

    def __init__(self, latitude_deg: float, longitude_deg: float) -> None:
        self.plane = LocalTangentPlane(latitude_deg, longitude_deg)

    @property
    def origin_deg(self) -> tuple[float, float]:
        return self.plane.latitude_deg, self.plane.longitude_deg

    def position(self, latitude_deg: float, longitude_deg: float) -> tuple[float, float]:
        """(east, north) m of a fix in the map frame; raises GeometryError for bad coordinates.

        The height is left out: the boat is on the sea surface, and the
        tangent plane's drop (d^2 / 2R, 8 m at 10 km) is not a height above it.
        """
        east, north, _ = self.plane.to_enu(latitude_deg, longitude_deg)
        return east, north


@dataclass(frozen=True)
class OdometryView:
    """A nav_msgs/Odometry's numbers: pose in ``map``, twist in ``base_link``."""

    east_m: float
    north_m: float
    orientation: Quaternion
    pose_covariance: tuple[float, ...]
    forward_mps: float
    port_mps: float
    yaw_rate_rad_s: float
    twist_covariance: tuple[float, ...]


def odometry_view(
    *,
    east_m: float,
    north_m: float,
    position_covariance_enu: Sequence[float],
    yaw_rad: float,
    yaw_rate_rad_s: float,
    velocity_east_mps: float,
    velocity_north_mps: float,
    heading_std_rad: float,
    yaw_rate_std_rad_s: float,
    velocity_std_mps: float,
    roll_pitch_std_rad: float,
    roll_pitch_rate_std_rad_s: float,
) -> OdometryView:
    """Pose from a fix's map position and the heading, twist from the GPS velocity rotated into base_link.

    `position_covariance_enu` is the fix's 3x3 ENU covariance (m^2, 9 numbers,
    sensor_msgs/NavSatFix's); its east-north block becomes the pose's x-y
    block, the up variance the z one (z itself is 0). The twist's x-y block is
    :func:`body_velocity_covariance`; the vertical speed is reported 0 with the
    GPS velocity variance. Raises ShapeError for a covariance that is not 9
    finite numbers, GeometryError for non-finite positions, yaws or speeds.
    """
    cov = np.asarray(position_covariance_enu, dtype=float)
    if cov.shape != (9,) or not np.all(np.isfinite(cov)):
        raise ShapeError(f"position covariance must be 9 finite numbers (3x3 ENU, m^2); found {cov.tolist()!r}")
    if not (math.isfinite(east_m) and math.isfinite(north_m) and math.isfinite(yaw_rate_rad_s)):
        raise GeometryError(f"position and yaw rate must be finite; found {east_m!r}, {north_m!r}, {yaw_rate_rad_s!r}")
    _check_std(yaw_rate_std_rad_s=yaw_rate_std_rad_s, roll_pitch_std_rad=roll_pitch_std_rad,
               roll_pitch_rate_std_rad_s=roll_pitch_rate_std_rad_s)
    pose = np.zeros((6, 6))
    pose[:3, :3] = cov.reshape(3, 3)
    pose[3, 3] = pose[4, 4] = roll_pitch_std_rad**2
    pose[5, 5] = heading_std_rad**2
    forward, port = body_velocity(velocity_east_mps, velocity_north_mps, yaw_rad)
    twist = np.zeros((6, 6))
    twist[:2, :2] = body_velocity_covariance(velocity_east_mps, velocity_north_mps, yaw_rad,
                                             velocity_std_mps=velocity_std_mps, heading_std_rad=heading_std_rad)
    twist[2, 2] = velocity_std_mps**2
    twist[3, 3] = twist[4, 4] = roll_pitch_rate_std_rad_s**2
    twist[5, 5] = yaw_rate_std_rad_s**2
    return OdometryView(
        east_m=east_m, north_m=north_m, orientation=yaw_quaternion(yaw_rad),
        pose_covariance=tuple(float(v) for v in pose.ravel()),
        forward_mps=forward, port_mps=port, yaw_rate_rad_s=yaw_rate_rad_s,
        twist_covariance=tuple(float(v) for v in twist.ravel()),
    )


@dataclass(frozen=True)
class LinePath:
    """A line in the map frame: its points (east, north) m from A to B, and the yaw along it (rad)."""

    line_id: int
    points_m: tuple[tuple[float, float], ...]
    yaw_rad: float


def line_path(line: GeoLine, frame: MapFrame) -> LinePath:
    """The line A -> B in the map frame: A, B, and its azimuth as an ENU yaw.

    A line is straight in the tangent plane at its own A (guidance's frame);
    seen from another origin its ends are exact and the chord between them is
    within millimetres of it for the missions guidance serves.
    """
    a = frame.position(line.start_latitude_deg, line.start_longitude_deg)
    b = frame.position(line.end_latitude_deg, line.end_longitude_deg)
    return LinePath(line.line_id, (a, b), math.atan2(b[1] - a[1], b[0] - a[0]))


class TrackHistory:
    """The track so far, bounded: a point kept when at least `min_spacing_m` from the last one kept,
    the oldest dropped past `max_points`.

    Points are (x, y) in any unit; `scale` gives metres per unit of each (1, 1
    for map metres; about (111320, 111320 cos(lat)) for (latitude, longitude) deg).
    """

    def __init__(self, *, max_points: int, min_spacing_m: float, scale: tuple[float, float] = (1.0, 1.0)) -> None:
        if max_points < 2:
            raise ShapeError(f"a track needs max_points >= 2; found {max_points}")
        if not (math.isfinite(min_spacing_m) and min_spacing_m >= 0.0):
            raise ShapeError(f"min_spacing_m must be finite and >= 0; found {min_spacing_m!r}")
        if not all(math.isfinite(v) and v > 0.0 for v in scale):
            raise ShapeError(f"scale must be two finite numbers > 0 (m per unit); found {scale!r}")
        self.min_spacing_m = min_spacing_m
        self.scale = (float(scale[0]), float(scale[1]))
        self._points: deque[tuple[float, float]] = deque(maxlen=max_points)

    def add(self, x: float, y: float) -> bool:
        """Offer a point; True when kept (a non-finite one never is)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return False
        if self._points:
            last_x, last_y = self._points[-1]
            if math.hypot((x - last_x) * self.scale[0], (y - last_y) * self.scale[1]) < self.min_spacing_m:
                return False
        self._points.append((x, y))
        return True

    @property
    def points(self) -> tuple[tuple[float, float], ...]:
        return tuple(self._points)

    def __len__(self) -> int:
        return len(self._points)


class StampedSamples:
    """The last few samples of one sensor by stamp (ns), to find the one that belongs to a fix.

    DDS does not order messages across topics: a fix may come before or after
    the heading or velocity sampled with it, so each is matched by stamp, never
    by arrival.
    """

    def __init__(self, *, max_age_ns: int, depth: int = 64) -> None:
        if max_age_ns < 0 or depth < 1:
            raise ShapeError(f"max_age_ns must be >= 0 and depth >= 1; found {max_age_ns}, {depth}")
        self.max_age_ns = max_age_ns
        self._samples: deque[tuple[int, tuple[float, ...]]] = deque(maxlen=depth)

    def add(self, stamp_ns: int, values: Sequence[float]) -> None:
        self._samples.append((int(stamp_ns), tuple(float(v) for v in values)))

    def nearest(self, stamp_ns: int) -> tuple[int, tuple[float, ...]] | None:
        """The sample whose stamp is nearest `stamp_ns` within max_age_ns either side, or None."""
        best = min(self._samples, key=lambda s: abs(s[0] - stamp_ns), default=None)
        if best is None or abs(best[0] - stamp_ns) > self.max_age_ns:
            return None
        return best


@dataclass(frozen=True)
class MatchedFix:
    """A fix (deg; its 3x3 ENU covariance, m^2, 9 numbers) with the heading (ENU yaw, rad; rate, rad/s) and the ENU
    GPS velocity (m/s) matched to its stamp: what one nav_msgs/Odometry is made of."""

    stamp_ns: int
    latitude_deg: float
    longitude_deg: float
    position_covariance_m2: tuple[float, ...]
    yaw_rad: float
    yaw_rate_rad_s: float
    velocity_east_mps: float
    velocity_north_mps: float


class FixMatcher:
    """The last good fix waiting for the heading and GPS velocity sampled with it, matched by stamp
    (:class:`StampedSamples`, each with its own age limit, ns), in whatever order they arrive.

    One fix waits at a time: a fix with another stamp replaces it, and
    :meth:`fix` says what the replaced one lacked. :meth:`take` hands the
    waiting fix over once both samples are there.
    """

    def __init__(self, *, heading_max_age_ns: int, velocity_max_age_ns: int) -> None:
        self.headings = StampedSamples(max_age_ns=heading_max_age_ns)
        self.velocities = StampedSamples(max_age_ns=velocity_max_age_ns)
        self._pending: tuple[int, float, float, tuple[float, ...]] | None = None

    def set_max_ages(self, *, heading_max_age_ns: int, velocity_max_age_ns: int) -> None:
        """New age limits, in force from the next match (the samples kept stay)."""
        self.headings.max_age_ns, self.velocities.max_age_ns = heading_max_age_ns, velocity_max_age_ns

    def heading(self, stamp_ns: int, yaw_rad: float, yaw_rate_rad_s: float) -> None:
        """A heading sample; raises GeometryError (nothing kept) for a non-finite yaw or rate."""
        if not (math.isfinite(yaw_rad) and math.isfinite(yaw_rate_rad_s)):
            raise GeometryError(f"non-finite yaw {yaw_rad!r} or rate {yaw_rate_rad_s!r}")
        self.headings.add(stamp_ns, (yaw_rad, yaw_rate_rad_s))

    def velocity(self, stamp_ns: int, east_mps: float, north_mps: float) -> None:
        """A GPS velocity sample (ENU); raises GeometryError (nothing kept) for a non-finite one."""
        if not (math.isfinite(east_mps) and math.isfinite(north_mps)):
            raise GeometryError(f"non-finite velocity {east_mps!r}, {north_mps!r}")
        self.velocities.add(stamp_ns, (east_mps, north_mps))

    def fix(self, stamp_ns: int, latitude_deg: float, longitude_deg: float,
            position_covariance_m2: Sequence[float]) -> str | None:
        """A good fix, now the one waiting. Returns what the waiting fix it replaces (another stamp) lacked,
        "heading" (checked first) or "velocity"; None when none was replaced."""
        lacked = None
        if self._pending is not None and self._pending[0] != stamp_ns:
            lacked = "heading" if self.headings.nearest(self._pending[0]) is None else "velocity"
        self._pending = (stamp_ns, latitude_deg, longitude_deg, tuple(position_covariance_m2))
        return lacked

    def take(self) -> MatchedFix | None:
        """The waiting fix with its samples, no longer waiting; None while one of them is missing (or no fix waits)."""
        if self._pending is None:
            return None
        stamp_ns, latitude_deg, longitude_deg, covariance = self._pending
        heading, velocity = self.headings.nearest(stamp_ns), self.velocities.nearest(stamp_ns)
        if heading is None or velocity is None:
            return None
        self._pending = None
        (yaw, yaw_rate), (east, north) = heading[1], velocity[1]
        return MatchedFix(stamp_ns, latitude_deg, longitude_deg, covariance, yaw, yaw_rate, east, north)


def mission_lines(flat_deg: Sequence[float]) -> list[GeoLine]:
    """[lat_a, lon_a, lat_b, lon_b, ...] (deg) -> lines with ids 1, 2, ..., as line_guidance numbers them;
    [0.0] (no mission at start) -> [].

    Raises ShapeError for a length that is not a multiple of 4, GeometryError for a bad line.
    """
    values = [float(v) for v in flat_deg]
    if values == [0.0]:
        return []
    if len(values) % 4:
        raise ShapeError(f"lines needs 4 numbers per line (lat_a, lon_a, lat_b, lon_b); found {len(values)}")
    return [GeoLine(i + 1, *values[4 * i:4 * i + 4]) for i in range(len(values) // 4)]
