"""The fault schedule: parsed and checked once, then asked by sim time (atlantis_sim.core.faults)."""

from __future__ import annotations

import math

import pytest

from atlantis_sim.core.errors import FaultScheduleError
from atlantis_sim.core.faults import FaultSchedule, FaultWindow, parse_windows


def test_windows_are_pairs_of_start_and_duration_in_time_order():
    windows = parse_windows("gps_silent_windows_s", [30.0, 5.0, 10, 2.5])
    assert windows == (FaultWindow(10.0, 2.5), FaultWindow(30.0, 5.0))
    assert windows[0].end_s == 12.5
    assert parse_windows("gps_silent_windows_s", []) == () and parse_windows("gps_silent_windows_s", None) == ()


def test_a_window_covers_its_start_and_not_its_end():
    s = FaultSchedule.from_values({"gps_no_fix_windows_s": [10.0, 5.0]})
    assert not s.gps_no_fix(9.99) and s.gps_no_fix(10.0) and s.gps_no_fix(14.99) and not s.gps_no_fix(15.0)
    assert not s.gps_silent(12.0) and not s.heading_silent(12.0) and not s.actuator_unplugged(12.0)


def test_windows_that_touch_are_fine():
    assert len(parse_windows("heading_silent_windows_s", [0.0, 1.0, 1.0, 1.0])) == 2


@pytest.mark.parametrize("values, match", [
    ([10.0], r"faults.gps_silent_windows_s takes pairs \[start_s, duration_s, ...\]; found 1 values: \[10.0\]"),
    ([10.0, 5.0, 20.0], "found 3 values"),
    ([-1.0, 5.0], "a window must start at or after 0 s; found start -1.0 s"),
    ([10.0, 0.0], "a window's duration must be positive; found 0.0 s at 10.0 s"),
    ([10.0, -2.0], "a window's duration must be positive; found -2.0 s at 10.0 s"),
    ([10.0, math.inf], r"window \[10.0, inf\] is not finite"),
    ([10.0, 5.0, 12.0, 1.0], r"windows \[10.0, 5.0\] and \[12.0, 1.0\] overlap \(the first ends at 15.0 s\)"),
    ("10 5", r"takes a list of numbers \(s\); found '10 5'"),
    (["a", "b"], "takes a list of numbers"),
])
def test_bad_windows_are_refused_with_what_was_wrong(values, match):
    with pytest.raises(FaultScheduleError, match=match):
        FaultSchedule.from_values({"gps_silent_windows_s": values})


def test_no_fix_and_silent_windows_may_not_overlap():
    with pytest.raises(FaultScheduleError, match=r"gps_no_fix_windows_s \[10.0, 5.0\] overlaps "
                                                  r"faults.gps_silent_windows_s \[14.0, 2.0\]"):
        FaultSchedule.from_values({"gps_no_fix_windows_s": [10.0, 5.0], "gps_silent_windows_s": [14.0, 2.0]})
    both = FaultSchedule.from_values({"gps_no_fix_windows_s": [10.0, 5.0], "gps_silent_windows_s": [15.0, 2.0]})
    assert both.gps_no_fix(14.9) and both.gps_silent(15.0)


def test_one_gps_epoch_jumps():
    s = FaultSchedule.from_values({"gps_jump_at_s": 20.05, "gps_jump_m": 50.0})
    epochs = [round(19.5 + 0.1 * k, 1) for k in range(12)]
    jumped = [t for t in epochs if s.gps_jump_north_m(t, 0.1) != 0.0]
    assert jumped == [20.1] and s.gps_jump_north_m(20.1, 0.1) == 50.0  # the first epoch at or after 20.05 s
    on_epoch = FaultSchedule.from_values({"gps_jump_at_s": 20.0, "gps_jump_m": -30.0})
    assert [t for t in epochs if on_epoch.gps_jump_north_m(t, 0.1)] == [20.0] and on_epoch.gps_jump_north_m(20.0, 0.1) == -30.0


def test_a_negative_jump_time_is_no_jump_and_the_empty_schedule_is_healthy():
    s = FaultSchedule.from_values({"gps_jump_at_s": -1.0, "gps_jump_m": 50.0})
    assert s.gps_jump_at_s is None and s.gps_jump_north_m(0.0, 0.1) == 0.0 and s.empty
    assert not FaultSchedule.from_values({"error_frames_at_s": [3.0]}).empty


def test_error_frame_bursts_fall_in_exactly_one_integration_step():
    s = FaultSchedule.from_values({"error_frames_at_s": [1.0, 1.005, 2.0]})
    steps = [(round(0.01 * k, 2), round(0.01 * (k + 1), 2)) for k in range(300)]
    counts = [s.error_frames_between(a, b) for a, b in steps]
    assert sum(counts) == 3
    assert counts[99] == 1 and counts[100] == 1 and counts[199] == 1  # (0.99, 1.0], (1.0, 1.01], (1.99, 2.0]


@pytest.mark.parametrize("values, match", [
    ({"error_frames_at_s": [-1.0]}, r"faults.error_frames_at_s takes times >= 0 s; found -1.0"),
    ({"error_frames_at_s": [math.nan]}, "faults.error_frames_at_s takes times >= 0 s; found nan"),
    ({"gps_jump_at_s": math.inf}, r"faults.gps_jump_at_s must be a time >= 0 s \(or none\); found inf"),
    ({"gps_jump_at_s": 1.0, "gps_jump_m": math.nan}, r"faults.gps_jump_m must be finite \(m north\); found nan"),
    ({"gps_jump_m": "far"}, "faults.gps_jump_m takes a number; found 'far'"),
])
def test_bad_scalars_are_refused(values, match):
    with pytest.raises(FaultScheduleError, match=match):
        FaultSchedule.from_values(values)


def test_a_fault_schedule_error_is_a_value_error_so_a_node_prints_one_clean_line():
    assert issubclass(FaultScheduleError, ValueError)
