"""A SetMission request answered by the core (core.navigation.mission, GuidanceStep.request_mission), without ROS.

The request's lines are stand-ins with atlantis_msgs/Line's field names; the
replies' words are the service's, which the line_guidance node copies into
its response unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from atlantis_gnc.core.navigation import (
    GuidanceStep,
    LocalTangentPlane,
    Mission,
    MissionError,
    MissionReply,
    check_mission,
    requested_lines,
)

ORIGIN = (36.8, -121.8)
PLANE = LocalTangentPlane(*ORIGIN)
END = PLANE.to_geodetic(2000.0, 0.0)[:2]

VALUES = {
    "gnc_period_s": 0.2, "pace_tolerance_s": 0.05, "sample_tolerance_s": 0.005, "velocity_max_age_s": 0.15,
    "rudder_max_age_s": 0.05, "heading_max_age_s": 0.05, "frozen_after_s": 2.0, "sample_wait_timeout_s": 0.05,
    "speed_floor_mps": 1.0, "normalization": "exact", "min_course_speed_mps": 0.3, "turn_capture_deg": 20.0,
    "lines": [0.0], "loop": False, "water_speed_max_age_s": 0.05,
    "fix_timeout_s": 0.08, "dead_reckoning_max_gap_s": 0.5, "max_speed_mps": 6.0, "outlier_sigma_factor": 5.0,
    "navigation_sigma_m": 0.5, "default_fix_sigma_m": 2.5, "outlier_reaccept_count": 5, "max_lines": 3,
    "max_line_length_m": 10_000.0,
}
"""The line_guidance node's defaults, no mission at start, at most 3 lines a request."""


@dataclass(frozen=True)
class Line:
    """atlantis_msgs/Line's fields."""

    id: int
    start_latitude_deg: float
    start_longitude_deg: float
    end_latitude_deg: float
    end_longitude_deg: float


class Untouchable:
    """A line whose fields must not be read (any read fails the test)."""

    def __getattr__(self, name: str) -> float:
        raise AssertionError(f"line field {name} read")


def line(line_id: int, start_m: tuple[float, float], end_m: tuple[float, float]) -> Line:
    a, b = PLANE.to_geodetic(*start_m), PLANE.to_geodetic(*end_m)
    return Line(line_id, a[0], a[1], b[0], b[1])


def guidance() -> GuidanceStep:
    return GuidanceStep.from_parameters(VALUES)


def test_requested_lines_copies_the_fields_in_order_as_sent():
    lines = [Line(4, 1.0, 2.0, 3.0, 4.0), Line(2, -1.5, 179.0, 90.0, -180.0)]
    assert requested_lines(lines) == [(4, 1.0, 2.0, 3.0, 4.0), (2, -1.5, 179.0, 90.0, -180.0)]
    assert requested_lines([]) == []


def test_a_good_request_is_built_offered_and_answered_with_its_count_and_first_id():
    step = guidance()
    reply = step.request_mission([line(7, (0, 0), (500, 0)), line(8, (500, 30), (0, 30))], loop=True)
    assert reply.accepted
    assert reply.message == "2 lines, first id 7; active from the next GNC step"
    assert isinstance(reply.mission, Mission) and [l.line_id for l in reply.mission.lines] == [7, 8]
    assert reply.mission.loop and reply.mission.turn_capture_rad == step.settings.turn_capture_rad
    assert step.offered is reply.mission and step.mission is None  # in force at the next step, not before


def test_the_built_lines_are_those_check_mission_builds():
    request = [line(1, (0, 0), (500, 0)), line(2, (500, 30), (0, 30))]
    reply = guidance().request_mission(request, loop=False)
    expected = check_mission(requested_lines(request), loop=False, max_lines=3)
    assert reply.mission is not None
    assert [(l.line_id, l.start_latitude_deg, l.end_longitude_deg, l.length_m) for l in reply.mission.lines] == \
        [(l.line_id, l.start_latitude_deg, l.end_longitude_deg, l.length_m) for l in expected]


def test_a_request_over_the_line_count_is_refused_before_a_line_is_read():
    step = guidance()
    reply = step.request_mission([Untouchable()] * 4, loop=False)
    assert reply == MissionReply(accepted=False, message="mission refused: a mission may have at most 3 lines; found 4")
    assert step.offered is None


@pytest.mark.parametrize(("request_lines", "why"), [
    ([], "a mission needs at least one line; found none"),
    ([line(1, (0, 0), (20_000, 0))], "line 1 is 20.0 km long; the longest accepted is 10 km"),
    ([Line(2, ORIGIN[0], ORIGIN[1], 91.0, ORIGIN[1])], "line 2: coordinates must be finite, latitudes in [-90, 90]"),
    ([line(3, (0, 0), (500, 0)), line(3, (500, 30), (0, 30))], "line ids must be unique within a mission; id 3 appears 2"),
    ([Line(-1, ORIGIN[0], ORIGIN[1], *END)], "the id must be an integer in [0, 4294967295]; found -1.0"),
])
def test_a_bad_request_is_refused_with_the_check_s_reason_and_an_earlier_offer_stays(request_lines, why):
    step = guidance()
    earlier = step.request_mission([line(9, (0, 0), (500, 0))], loop=False).mission
    reply = step.request_mission(request_lines, loop=False)
    assert not reply.accepted and reply.mission is None
    assert reply.message.startswith("mission refused: ") and why in reply.message
    assert step.offered is earlier


def test_the_reply_words_refusal_and_acceptance():
    refusal = MissionReply.refusal(MissionError("line 5 is too short"))
    assert refusal == MissionReply(accepted=False, message="mission refused: line 5 is too short", mission=None)
    mission = Mission(check_mission([(11, ORIGIN[0], ORIGIN[1], *END)]))
    acceptance = MissionReply.acceptance(mission)
    assert acceptance.accepted and acceptance.mission is mission
    assert acceptance.message == "1 lines, first id 11; active from the next GNC step"
    with pytest.raises(AttributeError):
        acceptance.accepted = False  # frozen
