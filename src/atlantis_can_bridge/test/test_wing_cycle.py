"""The wing's cycle frame, paced by the rudder commands' stamps (core.wing_cycle): a function of the stamps alone."""

from __future__ import annotations

import math

import pytest

from atlantis_can_bridge.core.wing_cycle import WingChange, WingCycle

MS = 1_000_000


def due_stamps_ms(cycle: WingCycle, stamps_ms: list[int]) -> list[int]:
    return [t for t in stamps_ms if cycle.due_with_command(t * MS)]


def test_the_first_command_and_then_the_first_at_or_past_each_second_carry_the_cycle():
    steps = list(range(50_000, 53_001, 200))  # a command each GNC period (0.2 s)
    assert due_stamps_ms(WingCycle(1.0), steps) == [50_000, 51_000, 52_000, 53_000]
    off_grid = list(range(50_130, 53_001, 200))  # a phase off the grid: the first command past each point
    assert due_stamps_ms(WingCycle(1.0), off_grid) == [50_130, 51_130, 52_130]


def test_the_same_stamps_give_the_same_frames_whatever_else_happens_between_them():
    """What the timer-driven cycle could not give: the choice depends on the stamps only (no clock is read)."""
    stamps = list(range(0, 90_001, 200))
    due = due_stamps_ms(WingCycle(1.0), stamps)
    assert due == due_stamps_ms(WingCycle(1.0), stamps) == list(range(0, 90_001, 1000))
    assert max(b - a for a, b in zip(due[:-1], due[1:], strict=True)) == 1000  # well inside the wing's own 3 s timeout


def test_a_repeated_or_older_stamp_is_never_due_twice_and_a_gap_gives_one_frame():
    cycle = WingCycle(1.0)
    assert cycle.due_with_command(10_000 * MS)
    assert not cycle.due_with_command(10_000 * MS)  # the same command again (a lockstep resend)
    assert not cycle.due_with_command(9_800 * MS)  # older (the gate refuses it; the cycle does not care)
    assert cycle.due_with_command(14_600 * MS)  # commands back after a gap: one frame, not one per missed second
    assert not cycle.due_with_command(14_800 * MS)
    assert cycle.due_with_command(15_000 * MS)


@pytest.mark.parametrize("period_s", [0.0, -1.0, math.inf, math.nan])
def test_a_period_that_is_not_positive_and_finite_is_refused(period_s):
    with pytest.raises(ValueError, match="period_s must be positive and finite; found"):
        WingCycle(period_s)


def test_a_commanded_change_goes_with_the_first_command_stamped_after_it():
    """Step k's WingCommand may reach the bridge before or after k's rudder command: it goes with k+1's either way."""
    for order in (("wing", "rudder"), ("rudder", "wing")):
        change, sent_with = WingChange(), []
        for k in range(3):
            stamp = (50_000 + 200 * k) * MS
            for what in order:
                if what == "wing" and k == 0:
                    change.commanded(stamp)
                elif what == "rudder" and change.due_with_command(stamp):
                    sent_with.append(k)
                    change.sent()
        assert sent_with == [1], order


def test_a_second_change_before_the_first_went_keeps_the_first_stamp_and_sent_clears_it():
    change = WingChange()
    change.commanded(10 * MS)
    change.commanded(20 * MS)
    assert not change.due_with_command(10 * MS) and change.due_with_command(11 * MS)
    change.sent()
    assert not change.due_with_command(10**12)
