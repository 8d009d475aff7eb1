"""RudderActuator: the DBC's actuator contract in sim time (latency, centring after the timeout, modes, refusals)."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from atlantis_can_bridge.core.command_gate import CommandMode
from atlantis_sim.core.actuator import ModuleStatus, RudderActuator, centring_rate_rad_s
from atlantis_sim.core.errors import SimModuleError

CONTROL, HOLD, OPEN_LOOP, SAFE = CommandMode.CONTROL, CommandMode.HOLD, CommandMode.OPEN_LOOP, CommandMode.SAFE
TAU_S, RATE_MAX = 0.5, math.radians(10.0)


def test_before_any_command_the_actuator_centres_a_centred_rudder_so_it_stays():
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    assert a.rate_at(0.0, 0.0) == 0.0 and a.rate_at(10.0, 0.0) == 0.0
    assert a.rate_at(10.0, 0.05) == pytest.approx(-0.05 / TAU_S)  # not centred at power-up: it centres it
    assert a.timeouts == 0 and a.status_at(10.0) is ModuleStatus.OK  # never had a command: no timeout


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


def test_without_a_valid_frame_for_the_timeout_it_centres_on_its_own_angle_and_counts_it():
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    a.command(0.2, CONTROL, received_s=0.0)
    assert a.rate_at(0.52, 0.1) == 0.2  # 0.5 s after the command took effect: still kept
    assert a.status_at(0.52) is ModuleStatus.OK
    assert a.rate_at(0.53, 0.05) == pytest.approx(-0.05 / TAU_S) and a.timed_out and a.timeouts == 1
    assert a.status_at(0.53) is ModuleStatus.ON_ITS_OWN
    assert a.rate_at(0.8, 0.3) == pytest.approx(-RATE_MAX)  # far from centre: bounded
    assert a.rate_at(0.9, -0.3) == pytest.approx(RATE_MAX) and a.timeouts == 1  # one timeout, counted once
    a.command(0.1, CONTROL, received_s=1.0)
    assert a.rate_at(1.02, 0.3) == 0.1 and not a.timed_out
    assert a.rate_at(1.6, 0.0) == 0.0 and a.timeouts == 2


def test_centring_law_is_first_order_and_rate_bounded():
    assert centring_rate_rad_s(0.02, time_constant_s=0.5, rate_max_rad_s=0.2) == pytest.approx(-0.04)
    assert centring_rate_rad_s(-0.02, time_constant_s=0.5, rate_max_rad_s=0.2) == pytest.approx(0.04)
    assert centring_rate_rad_s(0.4, time_constant_s=0.5, rate_max_rad_s=0.2) == -0.2
    assert centring_rate_rad_s(math.nan, time_constant_s=0.5, rate_max_rad_s=0.2) == 0.0


def test_centring_brings_the_rudder_to_centre_without_overshoot():
    """The actuator's own law, integrated at 100 Hz from 25 deg: bounded rate, then an exponential approach."""
    a = RudderActuator(latency_s=0.0, timeout_s=0.5)
    angle, dt, rates = math.radians(25.0), 0.01, []
    for k in range(1000):
        rate = a.rate_at(k * dt, angle)
        rates.append(rate)
        angle += rate * dt
        assert angle >= 0.0  # never past centre
    assert max(abs(r) for r in rates) == pytest.approx(RATE_MAX)
    assert angle < math.radians(0.01)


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
    assert a.rate_at(0.1, 0.1) == 0.0 and not a.timed_out  # a hold is a valid frame: it resets the timeout
    a.command(math.nan, CONTROL, received_s=0.2)
    assert a.rate_at(0.2, 0.1) == 0.0
    assert a.rate_at(0.65, 0.1) == 0.0 and a.timeouts == 0  # the NaN frame still counted as a valid frame at 0.2 s


@pytest.mark.parametrize("mode", [CONTROL, OPEN_LOOP, SAFE])
def test_control_open_loop_and_safe_are_rate_commands(mode):
    """SAFE is the bridge's failsafe: it computed the centring rate, the actuator applies it as any rate."""
    a = RudderActuator(latency_s=0.02, timeout_s=0.5)
    a.command(-0.05, mode, received_s=1.0)
    assert a.rate_at(1.02, 0.2) == -0.05 and not a.timed_out


def test_refused_frames_are_counted_and_shown_in_the_status_for_the_refusal_window():
    a = RudderActuator(latency_s=0.02, timeout_s=0.5, refusal_window_s=1.0)
    a.command(0.1, CONTROL, received_s=0.0)
    a.refuse(received_s=0.1)
    a.refuse(received_s=0.3)
    assert a.refused == 2
    assert a.rate_at(0.4, 0.0) == 0.1  # a refused frame changes nothing in the motion
    assert a.status_at(0.4) is ModuleStatus.REFUSING
    assert a.status_at(1.3) is ModuleStatus.REFUSING  # 1 s after the last refusal
    assert a.rate_at(1.31, 0.0) == 0.0 and a.status_at(1.31) is ModuleStatus.ON_ITS_OWN  # timed out by now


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
    assert a.rate_at(1.02, 0.1) == 0.2
    assert a.rate_at(1.05, 0.1) == 0.0  # then the later frame, the hold
    assert a.last_valid_s == pytest.approx(1.05)


@pytest.mark.parametrize("kwargs, match", [
    ({"latency_s": -0.01, "timeout_s": 0.5}, "actuator latency_s must be >= 0; found -0.01"),
    ({"latency_s": math.nan, "timeout_s": 0.5}, "actuator latency_s must be >= 0; found nan"),
    ({"latency_s": 0.02, "timeout_s": 0.0}, "actuator timeout_s must be positive; found 0.0"),
    ({"latency_s": 0.02, "timeout_s": math.inf}, "actuator timeout_s must be positive; found inf"),
    ({"latency_s": 0.02, "timeout_s": 0.5, "centring_time_constant_s": 0.0},
     "actuator centring_time_constant_s must be positive; found 0.0"),
    ({"latency_s": 0.02, "timeout_s": 0.5, "centring_rate_max_rad_s": -0.1},
     "actuator centring_rate_max_rad_s must be positive; found -0.1"),
])
def test_the_actuator_refuses_bad_settings(kwargs, match):
    with pytest.raises(SimModuleError, match=match):
        RudderActuator(**kwargs)


def test_the_actuator_core_does_not_import_rclpy():
    code = "import sys, atlantis_sim.core.actuator; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_at_the_same_effect_time_a_steps_answer_is_in_force_after_an_out_of_step_safe_frame():
    """Lockstep: the bridge's own SAFE frame and a step's answer can reach the blocked plant in either order."""
    for order in ((True, False), (False, True)):
        a = RudderActuator(latency_s=0.02, timeout_s=0.5)
        for in_step in order:
            a.command(0.1 if in_step else -0.2, CONTROL if in_step else SAFE, received_s=1.0, in_step=in_step)
        assert a.rate_at(1.02, 0.0) == 0.1 and not a.pending
