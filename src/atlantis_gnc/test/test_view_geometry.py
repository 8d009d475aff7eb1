"""What each standard view shows (core.views.geometry) and the fix matched to its samples (core.views.FixMatcher),
without ROS: known answers in the map frame at a mission's first line start."""

from __future__ import annotations

import math

import numpy as np
import pytest

from atlantis_gnc.core.common import GeometryError, ShapeError
from atlantis_gnc.core.navigation import GeoLine, LocalTangentPlane
from atlantis_gnc.core.views import (
    FixMatcher,
    ImuView,
    MapFrame,
    MapPose,
    MarkerKind,
    MarkerView,
    Rgba,
    ViewNoise,
    fix_covariance,
    imu_covariances,
    imu_view,
    map_frame_at_start,
    marker_views,
    markers_due,
    odometry_view,
    path_poses,
    yaw_quaternion,
)

ORIGIN = (36.8, -121.8)
PLANE = LocalTangentPlane(*ORIGIN)
FRAME = MapFrame(*ORIGIN)
NOISE = ViewNoise(heading_std_rad=0.01, yaw_rate_std_rad_s=0.005, roll_pitch_std_rad=0.09,
                  roll_pitch_rate_std_rad_s=0.08, velocity_std_mps=0.05, position_std_m=0.36)
PARAMETERS = {"heading_std_deg": 0.5, "yaw_rate_std_deg_s": 0.3, "roll_pitch_std_deg": 5.0,
              "roll_pitch_rate_std_deg_s": 5.0, "velocity_std_mps": 0.05, "position_std_m": 0.36}
"""The standard_views node's defaults."""


def line(line_id: int, start_m: tuple[float, float], end_m: tuple[float, float]) -> GeoLine:
    a, b = PLANE.to_geodetic(*start_m), PLANE.to_geodetic(*end_m)
    return GeoLine(line_id, a[0], a[1], b[0], b[1])


EAST = line(1, (0.0, 0.0), (500.0, 0.0))
BACK = line(2, (500.0, 30.0), (0.0, 30.0))


# --- noise, IMU, fix covariance ---------------------------------------------------

def test_view_noise_of_the_parameters_is_in_radians_and_checked():
    noise = ViewNoise.from_parameters(PARAMETERS)
    assert noise.heading_std_rad == math.radians(0.5) and noise.yaw_rate_std_rad_s == math.radians(0.3)
    assert noise.roll_pitch_std_rad == noise.roll_pitch_rate_std_rad_s == math.radians(5.0)
    assert noise.velocity_std_mps == 0.05 and noise.position_std_m == 0.36
    with pytest.raises(ValueError, match="the views' parameters have no position_std_m"):
        ViewNoise.from_parameters({k: v for k, v in PARAMETERS.items() if k != "position_std_m"})
    with pytest.raises(ShapeError, match="velocity_std_mps must be a finite standard deviation >= 0; found -0.1"):
        ViewNoise.from_parameters({**PARAMETERS, "velocity_std_mps": -0.1})
    with pytest.raises(ShapeError, match="heading_std_rad must be a finite standard deviation >= 0; found nan"):
        ViewNoise(**{**vars(NOISE), "heading_std_rad": math.nan})


def test_imu_view_is_the_yaw_quaternion_the_rate_and_the_covariances_of_the_noise():
    view = imu_view(math.pi / 2, 0.25, NOISE)
    assert isinstance(view, ImuView)
    assert view.orientation == yaw_quaternion(math.pi / 2) and view.yaw_rate_rad_s == 0.25
    assert view.covariances == imu_covariances(heading_std_rad=0.01, yaw_rate_std_rad_s=0.005, roll_pitch_std_rad=0.09,
                                               roll_pitch_rate_std_rad_s=0.08)
    assert view.covariances.orientation[8] == pytest.approx(1e-4) and view.covariances.linear_acceleration[0] == -1.0


@pytest.mark.parametrize(("yaw", "rate"), [(math.nan, 0.0), (0.0, math.inf)])
def test_imu_view_refuses_a_non_finite_sample_naming_both_values(yaw, rate):
    with pytest.raises(GeometryError, match=rf"non-finite yaw {yaw!r} or rate {rate!r}"):
        imu_view(yaw, rate, NOISE)


def test_a_fix_covariance_is_its_own_or_from_the_position_std():
    own = [1.0, 0.1, 0.0, 0.1, 2.0, 0.0, 0.0, 0.0, 9.0]
    assert fix_covariance(np.array(own), position_std_m=0.36) == tuple(own)
    assert all(type(v) is float for v in fix_covariance(np.array(own), position_std_m=0.36))
    var = 0.36**2
    assert fix_covariance(None, position_std_m=0.36) == (var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4.0 * var)


# --- the map frame at start, the path -------------------------------------------------

def test_the_map_frame_at_start_is_the_origin_else_the_lowest_id_s_start_else_none():
    assert map_frame_at_start([10.0, 20.0], [EAST]).origin_deg == (10.0, 20.0)
    assert map_frame_at_start([0.0], [BACK, EAST]).origin_deg == (EAST.start_latitude_deg, EAST.start_longitude_deg)
    assert map_frame_at_start([0.0], []) is None
    with pytest.raises(ShapeError, match=r"parameter origin must be \[lat_deg, lon_deg\] or \[0.0\]; found \[1.0, 2.0, 3.0\]"):
        map_frame_at_start([1.0, 2.0, 3.0], [])
    with pytest.raises(GeometryError):
        map_frame_at_start([95.0, 0.0], [])


def test_path_poses_are_a_and_b_oriented_along_the_line():
    a, b = path_poses(BACK, FRAME)
    assert (a.east_m, a.north_m) == pytest.approx((500.0, 30.0), abs=1e-4)
    assert (b.east_m, b.north_m) == pytest.approx((0.0, 30.0), abs=1e-4)
    assert a.orientation == b.orientation
    assert 2.0 * math.atan2(a.orientation.z, a.orientation.w) == pytest.approx(math.pi, abs=1e-6)  # heading west


def test_markers_are_due_first_then_once_per_period_and_after_the_clock_went_back():
    assert markers_due(5, None, 500)
    assert not markers_due(1_400, 1_000, 500) and markers_due(1_500, 1_000, 500)
    assert markers_due(900, 1_000, 500)  # a restarted simulation
    assert markers_due(1_000, 1_000, 0)  # period 0: every fix


# --- markers -------------------------------------------------------------------------

def odometry(east_m: float, north_m: float, yaw_rad: float):
    return odometry_view(east_m=east_m, north_m=north_m, position_covariance_enu=[0.1, 0, 0, 0, 0.1, 0, 0, 0, 0.4],
                         yaw_rad=yaw_rad, yaw_rate_rad_s=0.0, velocity_east_mps=2.0, velocity_north_mps=0.0,
                         heading_std_rad=0.01, yaw_rate_std_rad_s=0.005, velocity_std_mps=0.05, roll_pitch_std_rad=0.09,
                         roll_pitch_rate_std_rad_s=0.08)


def test_the_full_scene_mission_active_line_track_and_boat_sized_by_the_boat():
    boat = odometry(120.0, 1.5, 0.1)
    mission, active, track, arrow = marker_views(lines=[EAST, BACK], active_line_id=2, frame=FRAME,
                                                 track_points_m=[(0.0, 0.0), (60.0, 1.0), (120.0, 1.5)], boat=boat,
                                                 boat_length_m=5.8)
    assert (mission.ns, mission.kind, mission.color) == ("mission", MarkerKind.LINE_LIST, Rgba(0.5, 0.5, 0.5, 0.8))
    np.testing.assert_allclose(mission.points_m, [(0, 0), (500, 0), (500, 30), (0, 30)], atol=1e-6)
    assert mission.scale_m == (0.1 * 5.8, 0.0, 0.0) and mission.pose is None
    assert (active.ns, active.kind, active.color) == ("active_line", MarkerKind.LINE_STRIP, Rgba(0.0, 0.8, 0.0))
    np.testing.assert_allclose(active.points_m, [(500, 30), (0, 30)], atol=1e-6)
    assert active.scale_m == (0.2 * 5.8, 0.0, 0.0)
    assert (track.ns, track.kind, track.color) == ("track", MarkerKind.LINE_STRIP, Rgba(0.1, 0.4, 1.0))
    assert track.points_m == ((0.0, 0.0), (60.0, 1.0), (120.0, 1.5)) and track.scale_m == (0.05 * 5.8, 0.0, 0.0)
    assert arrow == MarkerView("boat", MarkerKind.ARROW, Rgba(1.0, 0.2, 0.2), (5.8, 0.4 * 5.8, 0.4 * 5.8),
                               pose=MapPose(120.0, 1.5, yaw_quaternion(0.1)))


def test_before_the_first_odometry_only_the_mission_and_no_active_line_that_is_not_in_it():
    (mission,) = marker_views(lines=[EAST], active_line_id=7, frame=FRAME, track_points_m=[(0.0, 0.0)], boat=None,
                              boat_length_m=5.8)
    assert mission.ns == "mission" and len(mission.points_m) == 2
    (empty,) = marker_views(lines=[], active_line_id=0, frame=FRAME, track_points_m=[], boat=None, boat_length_m=1.0)
    assert empty.points_m == () and empty.scale_m == (0.1, 0.0, 0.0)


def test_a_colour_out_of_range_is_refused():
    with pytest.raises(ShapeError, match=r"colour channels must be in \[0, 1\]; found \(1.5, 0.0, 0.0, 1.0\)"):
        Rgba(1.5, 0.0, 0.0)


# --- a fix matched to its heading and velocity ---------------------------------------------

MS = 1_000_000
COV = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 4.0)


def matcher() -> FixMatcher:
    return FixMatcher(heading_max_age_ns=50 * MS, velocity_max_age_ns=150 * MS)


def test_a_fix_waits_for_its_heading_and_velocity_in_any_order():
    m = matcher()
    assert m.take() is None
    assert m.fix(1_000 * MS, ORIGIN[0], ORIGIN[1], COV) is None
    assert m.take() is None  # neither sample yet
    m.velocity(1_100 * MS, 2.0, 0.5)  # within the velocity's 150 ms
    assert m.take() is None
    m.heading(990 * MS, 0.3, 0.01)
    fix = m.take()
    assert fix is not None and (fix.stamp_ns, fix.latitude_deg, fix.longitude_deg) == (1_000 * MS, *ORIGIN)
    assert (fix.yaw_rad, fix.yaw_rate_rad_s, fix.velocity_east_mps, fix.velocity_north_mps) == (0.3, 0.01, 2.0, 0.5)
    assert fix.position_covariance_m2 == COV
    assert m.take() is None  # handed over once


def test_a_fix_replaced_before_its_samples_came_says_what_it_lacked():
    m = matcher()
    m.fix(1_000 * MS, *ORIGIN, COV)
    assert m.fix(1_000 * MS, *ORIGIN, COV) is None  # the same stamp again: not a replacement
    assert m.fix(1_100 * MS, *ORIGIN, COV) == "heading"
    m.heading(1_100 * MS, 0.0, 0.0)
    assert m.fix(1_200 * MS, *ORIGIN, COV) == "velocity"
    m.heading(1_200 * MS, 0.0, 0.0)
    m.velocity(1_200 * MS, 1.0, 0.0)
    assert m.take() is not None and m.fix(1_300 * MS, *ORIGIN, COV) is None  # the last one was taken


def test_the_age_limits_apply_from_the_next_match():
    m = matcher()
    m.heading(1_000 * MS, 0.0, 0.0)
    m.velocity(1_000 * MS, 1.0, 0.0)
    m.fix(1_040 * MS, *ORIGIN, COV)
    m.set_max_ages(heading_max_age_ns=30 * MS, velocity_max_age_ns=150 * MS)
    assert m.take() is None  # the heading is 40 ms away now
    m.set_max_ages(heading_max_age_ns=40 * MS, velocity_max_age_ns=150 * MS)
    assert m.take() is not None


def test_non_finite_samples_are_refused_and_not_kept():
    m = matcher()
    with pytest.raises(GeometryError, match="non-finite yaw nan or rate 0.0"):
        m.heading(1_000 * MS, math.nan, 0.0)
    with pytest.raises(GeometryError, match="non-finite velocity 1.0, inf"):
        m.velocity(1_000 * MS, 1.0, math.inf)
    m.fix(1_000 * MS, *ORIGIN, COV)
    assert m.fix(1_100 * MS, *ORIGIN, COV) == "heading"  # the refused heading was not kept
