"""RudderActuator: the DBC's actuator contract in sim time (latency, hold after the timeout, HOLD mode)."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from atlantis_sim.core.actuator import RudderActuator

CONTROL, HOLD, OPEN_LOOP = 0, 1, 2


def test_before_any_command_the_actuator_holds():
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    assert a.rate_at(0.0) == 0.0 and a.rate_at(10.0) == 0.0
    assert a.timeouts == 0  # never had a command: nothing timed out


def test_a_command_takes_effect_after_the_latency_and_lasts_until_the_next():
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    a.command(0.2, CONTROL, received_s=1.0)
    assert a.rate_at(1.0) == 0.0
    assert a.rate_at(1.01) == 0.0
    assert a.rate_at(1.02) == 0.2  # exactly the latency after it reached the actuator
    a.command(-0.1, OPEN_LOOP, received_s=1.2)
    assert a.rate_at(1.21) == 0.2
    assert a.rate_at(1.22) == -0.1
    assert a.rate_at(1.5) == -0.1


def test_a_zero_latency_acts_at_once():
    a = RudderActuator(latency_s=0.0, timeout_s=0.5)
    a.command(0.3, CONTROL, received_s=2.0)
    assert a.rate_at(2.0) == 0.3


def test_without_a_valid_frame_for_the_timeout_it_holds_and_counts_it():
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    a.command(0.2, CONTROL, received_s=0.0)
    assert a.rate_at(0.52) == 0.2  # 0.5 s after the command took effect: still kept
    assert a.rate_at(0.53) == 0.0 and a.timed_out and a.timeouts == 1
    assert a.rate_at(0.8) == 0.0 and a.timeouts == 1  # one timeout, counted once
    a.command(0.1, CONTROL, received_s=1.0)
    assert a.rate_at(1.02) == 0.1 and not a.timed_out
    assert a.rate_at(1.6) == 0.0 and a.timeouts == 2


def test_commands_every_gnc_period_never_time_out():
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    rates = []
    for k in range(50):
        a.command(0.01 * (k % 7), CONTROL, received_s=0.2 * k)
        rates += [a.rate_at(0.2 * k + 0.01 * j) for j in range(20)]
    assert a.timeouts == 0 and not a.timed_out
    assert rates[20:40] == [0.0] * 2 + [0.01] * 18  # command 0 (rate 0) until 0.22 s, then command 1


def test_hold_mode_and_non_finite_rates_are_rate_zero():
    a = RudderActuator(latency_s=0.0, timeout_s=0.5)
    a.command(0.2, CONTROL, received_s=0.0)
    a.command(0.3, HOLD, received_s=0.1)
    assert a.rate_at(0.1) == 0.0 and not a.timed_out  # a hold is a valid frame: it resets the timeout
    a.command(math.nan, CONTROL, received_s=0.2)
    assert a.rate_at(0.2) == 0.0
    assert a.rate_at(0.65) == 0.0 and a.timeouts == 0  # the NaN frame still counted as a valid frame at 0.2 s


def test_several_commands_due_in_one_step_leave_the_latest_in_force():
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    for k, rate in enumerate((0.1, 0.2, 0.3)):
        a.command(rate, CONTROL, received_s=0.001 * k)
    assert a.rate_at(0.05) == 0.3 and not a.pending


def test_commands_take_effect_in_time_order_whatever_order_they_came_in():
    """In lockstep a command is applied at its fix's time; a frame that came in meanwhile must not block it."""
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    a.command(0.0, HOLD, received_s=1.03)  # a frame that reached the actuator at 1.03 s (acts at 1.05 s)
    a.command(0.2, CONTROL, received_s=1.0)  # the answer to the fix at 1.0 s, applied at that fix's time (1.02 s)
    assert a.rate_at(1.02) == 0.2
    assert a.rate_at(1.05) == 0.0  # then the later frame, the hold
    assert a.last_valid_s == pytest.approx(1.05)


@pytest.mark.parametrize("kwargs, match", [
    ({"latency_s": -0.01, "timeout_s": 0.5}, "actuator latency_s must be >= 0; found -0.01"),
    ({"latency_s": math.nan, "timeout_s": 0.5}, "actuator latency_s must be >= 0; found nan"),
    ({"latency_s": 0.02, "timeout_s": 0.0}, "actuator timeout_s must be positive; found 0.0"),
    ({"latency_s": 0.02, "timeout_s": math.inf}, "actuator timeout_s must be positive; found inf"),
])
def test_the_actuator_refuses_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RudderActuator(**kwargs)


def test_the_actuator_core_does_not_import_rclpy():
    code = "import sys, atlantis_sim.core.actuator; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
