"""The simulated wing: WingCommand frames (the DBC's check), FEATHER and TRIM, the 3 s contract, the plant's thrust."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import pytest

from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.rudder_frame import CommandCheck
from atlantis_can_bridge.core.wing_frame import wing_command_frame
from atlantis_sim.core.actuator import ModuleStatus
from atlantis_sim.core.errors import SimModuleError
from atlantis_sim.core.plant import CatamaranPlant, PlantParameters, Propulsion
from atlantis_sim.core.wing import WingCommandReceiver, WingMode, WingModule

CODEC = CanCodec()
WING = PlantParameters(propulsion=Propulsion.WING_SAIL, wind_gust_std_mps=0.0, wave_yaw_rate_std_rad_s=0.0,
                       wave_sway_std_mps=0.0)


def test_the_wing_checks_its_frames_through_the_dbc():
    receiver = WingCommandReceiver(CODEC)
    frame_id, good = wing_command_frame(CODEC, mode=WingMode.FEATHER, counter=7)
    assert frame_id == 0x210 and len(good) == 4
    assert receiver.check(frame_id, good) == (CommandCheck.VALID, WingMode.FEATHER)
    assert receiver.check(frame_id, good)[0] is CommandCheck.REPEATED_COUNTER  # the same frame again
    _, next_frame = wing_command_frame(CODEC, mode=WingMode.TRIM, counter=8)
    assert receiver.check(frame_id, next_frame[:3] + bytes([next_frame[3] ^ 0x10]))[0] is CommandCheck.BAD_CHECKSUM
    assert receiver.check(frame_id, next_frame[:3])[0] is CommandCheck.UNDECODABLE  # 3 bytes
    assert receiver.check(frame_id, next_frame) == (CommandCheck.VALID, WingMode.TRIM)
    assert (receiver.accepted, receiver.refused_repeated, receiver.refused_checksum, receiver.refused_undecodable) == (2, 1, 1, 1)


def test_feather_and_trim_are_obeyed_from_the_time_they_take_effect():
    wing = WingModule()
    wing.command(WingMode.TRIM, at_s=0.5)
    assert wing.mode_at(1.0) is WingMode.TRIM
    wing.command(WingMode.FEATHER, at_s=1.2)
    assert wing.mode_at(1.2) is WingMode.FEATHER and wing.status_at(1.2) is ModuleStatus.OK  # commanded, not on its own
    wing.command(WingMode.TRIM, at_s=2.0)
    assert wing.mode_at(2.0) is WingMode.TRIM and wing.timeouts == 0


def test_without_a_valid_frame_for_3_s_the_wing_feathers_until_the_next():
    wing = WingModule(timeout_s=3.0, first_frame_grace_s=5.0)
    wing.command(WingMode.TRIM, at_s=1.0)
    assert wing.mode_at(4.0) is WingMode.TRIM  # exactly 3 s: not yet
    assert wing.mode_at(4.01) is WingMode.FEATHER and wing.timeouts == 1
    assert wing.status_at(4.01) is ModuleStatus.ON_ITS_OWN
    assert wing.mode_at(9.0) is WingMode.FEATHER and wing.timeouts == 1
    wing.command(WingMode.TRIM, at_s=9.5)
    assert wing.mode_at(9.5) is WingMode.TRIM and wing.status_at(9.5) is ModuleStatus.OK


def test_at_power_up_the_count_starts_after_the_grace_or_at_the_first_frame():
    late = WingModule(timeout_s=3.0, first_frame_grace_s=5.0)
    assert late.mode_at(7.99) is WingMode.TRIM  # no frame yet: trims through the grace and 3 s more
    assert late.mode_at(8.01) is WingMode.FEATHER
    early = WingModule(timeout_s=3.0, first_frame_grace_s=5.0)
    early.command(WingMode.TRIM, at_s=0.3)
    assert early.mode_at(3.3) is WingMode.TRIM and early.mode_at(3.31) is WingMode.FEATHER


def test_timeout_zero_turns_the_contract_off_and_refusals_show_in_the_status():
    wing = WingModule(timeout_s=0.0)
    assert wing.mode_at(1e6) is WingMode.TRIM and wing.timeouts == 0
    wing.refuse(at_s=10.0)
    assert wing.status_at(10.5) is ModuleStatus.REFUSING and wing.status_at(11.5) is ModuleStatus.OK


@pytest.mark.parametrize("kwargs, match", [
    ({"timeout_s": -1.0}, r"wing timeout_s must be >= 0 \(0: no timeout\); found -1.0"),
    ({"timeout_s": math.nan}, "wing timeout_s must be >= 0"),
    ({"first_frame_grace_s": -0.1}, "wing first_frame_grace_s must be >= 0; found -0.1"),
    ({"refusal_window_s": 0.0}, "wing refusal_window_s must be positive; found 0.0"),
])
def test_the_wing_refuses_bad_settings(kwargs, match):
    with pytest.raises(SimModuleError, match=match):
        WingModule(**kwargs)


def run(plant: CatamaranPlant, seconds: float) -> None:
    for _ in range(round(seconds / plant.params.step_s)):
        plant.step(0.0)


def test_a_feathered_wing_gives_no_thrust_the_boat_coasts_down_and_the_tail_reads_zero():
    plant = CatamaranPlant(WING)
    run(plant, 5.0)
    sailing = plant.state.water_speed_mps
    assert sailing == pytest.approx(0.4 * 6.0, rel=1e-6)  # steady wind, no gusts: V = k * wind
    assert abs(plant.sensors().wing_tail_angle_rad) == pytest.approx(WING.wing_tail_trim_rad)
    plant.wing_feathered = True
    run(plant, WING.speed_lag_s)
    assert plant.state.water_speed_mps == pytest.approx(sailing * math.exp(-1), rel=0.01)  # the speed lag, to 0
    assert plant.sensors().wing_tail_angle_rad == 0.0
    run(plant, 10 * WING.speed_lag_s)
    assert plant.state.water_speed_mps < 0.01
    plant.wing_feathered = False  # trimmed again: it sails again
    run(plant, 10 * WING.speed_lag_s)
    assert plant.state.water_speed_mps == pytest.approx(sailing, rel=1e-3)


def test_the_trolling_motor_ignores_the_wing():
    motor = replace(WING, propulsion=Propulsion.TROLLING_MOTOR)
    plant = CatamaranPlant(motor)
    plant.wing_feathered = True
    run(plant, 30.0)
    assert plant.state.water_speed_mps == pytest.approx(motor.cruise_speed_mps)


def test_a_healthy_trimmed_run_is_bit_identical_to_one_that_never_heard_of_the_wing():
    a, b = CatamaranPlant(replace(WING, wind_gust_std_mps=1.6)), CatamaranPlant(replace(WING, wind_gust_std_mps=1.6))
    b.wing_feathered = False
    for k in range(2000):
        a.step(0.01 * math.sin(k / 50))
        b.step(0.01 * math.sin(k / 50))
    assert a.state == b.state and a.sensors() == b.sensors()


def test_the_wing_core_does_not_import_rclpy():
    code = "import sys, atlantis_sim.core.wing, atlantis_sim.core.faults; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
