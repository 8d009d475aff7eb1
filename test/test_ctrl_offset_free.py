"""Offset-free line following on an identified model, offline, seeded.

The model is identified as the demo does it (the identification pilot at
1.5, 2.5 and 3.5 m/s, OKID p = 80, ERA/DC, order 4, EXACT normalization),
but from offline passes; the controller is the design tool's default (its
form, its disturbance states, the smallest y_max of its grid keeping a delay
margin of one GNC period). The plant is atlantis_sim's with the actuator's
0.02 s command latency. `data/demo_model_trim_windup.yaml` is a model the
demo identified from its bags, on which a trim estimate propagated with the
command instead of the rate that moved the rudder winds up at the rudder's
angle stops during a 5 m approach (the loop then limit-cycles).
"""

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import atlantis_gnc.core.identification.pilot as pilot_module
import atlantis_sim.core.offline as offline
import atlantis_sim.core.plant as plant_module
from atlantis_gnc.core.common import GNC_PERIOD_S
from atlantis_gnc.core.control import ControllerKind, LqgController, design_controller, load_controller, measurement
from atlantis_gnc.core.control.disturbance import Augmentation, Disturbance
from atlantis_gnc.core.control.governor import ReferenceGovernor
from atlantis_gnc.core.design import loop_margins
from atlantis_gnc.core.identification import identify
from atlantis_gnc.core.model import IoRecord, Normalization, SpeedNormalization, load_model, save_model
from atlantis_gnc.core.navigation import GeoLine, LocalTangentPlane
from atlantis_gnc.tools import design as tool

pytestmark = pytest.mark.e2e  # identified models flown offline in closed loop for minutes

ORIGIN = (36.8, -121.8)
RATE = math.radians(25.0)
DESIGN_SPEED_MPS = 2.0
WINDUP_MODEL = Path(__file__).parent / "data" / "demo_model_trim_windup.yaml"


def east_line(length_m=5000.0):
    lat, lon, _ = LocalTangentPlane(*ORIGIN).to_geodetic(length_m, 0.0)
    return GeoLine(1, ORIGIN[0], ORIGIN[1], lat, lon)


class Boat(plant_module.CatamaranPlant):
    """The plant with a 0.02 s command latency (2 of the 20 integration steps of a GNC period)."""

    def __init__(self, params):
        super().__init__(params)
        self.calls, self.previous, self.current = 0, 0.0, 0.0

    def step(self, command):
        if self.calls % 20 == 0:
            self.previous, self.current = self.current, command
        self.calls += 1
        return super().step(self.previous if (self.calls - 1) % 20 < 2 else self.current)


def identified_model(seed=100):
    norm = SpeedNormalization(Normalization.EXACT)
    records = []
    for i, v in enumerate((1.5, 2.5, 3.5)):
        plant = Boat(plant_module.PlantParameters(cruise_speed_mps=v, seed=seed + i))
        pilot = pilot_module.IdentificationPilot(pilot_module.PilotParameters(seed=seed + i))
        clock = itertools.count()

        def law(e, pilot=pilot, clock=clock):
            return pilot.command(next(clock) * 0.2, e.cross_track_m, e.azimuth_error_rad, e.rudder_angle_rad)

        run = offline.run_offline(plant, east_line(), law, duration_s=2 * 250.0 / v, normalization=norm)
        yn, psin = norm.normalize(run.cross_track_m, run.azimuth_error_rad, run.speed_mps)
        records.append(IoRecord(u=run.command_rad_s[:, None], y=np.column_stack([yn, psin, run.rudder_angle_rad]),
                                dt_s=0.2, name=f"pass_{v:g}mps"))
    return identify(records, p=80, order=4, normalization=Normalization.EXACT).model


def default_design(model, grid_m=None):
    """The tool's default LQG on `model` (what `atlantis-design MODEL -o OUT` writes; `grid_m`: on that grid)."""
    spec = tool.default_disturbances(DESIGN_SPEED_MPS, rudder_trim=tool.DEFAULT_DISTURBANCES in ("rudder_trim", "both"),
                                     cross_track_drift=tool.DEFAULT_DISTURBANCES in ("cross_track_drift", "both"))
    grid = grid_m or [y for y in tool.MARGIN_GRID_M if y >= tool.DEFAULT_MIN_CROSS_TRACK_MAX_M]
    _, design, margins = tool.default_cross_track_max(
        model, kind=ControllerKind.LQG, design_speed_mps=DESIGN_SPEED_MPS, rudder_rate_max_rad_s=RATE,
        form=tool.DEFAULT_FORM, disturbances=spec, rudder_angle_max_rad=math.radians(tool.DEFAULT_RUDDER_ANGLE_MAX_DEG),
        grid_m=grid)
    return design, margins


def run(design, *, seed, duration_s=300.0, start_m=2.0, trim_at_s=math.inf, trim_rad=0.0, current_north_mps=0.0):
    params = plant_module.PlantParameters(cruise_speed_mps=2.0, seed=seed, current_north_mps=current_north_mps,
                                          rudder_trim_step_at_s=trim_at_s if math.isfinite(trim_at_s) else 0.0,
                                          rudder_trim_step_rad=trim_rad)
    plant = Boat(params)
    plant.state = replace(plant.state, north_m=start_m)
    controller = LqgController(design)
    governor = ReferenceGovernor(design)  # as the lqg_controller node flies it (core.control.governor)

    def law(e):
        y = governor.shift(controller, measurement(e, normalized=True), e.normalization_speed_mps or e.speed_mps)
        return controller.step(y).rudder_rate_rad_s

    return offline.run_offline(plant, east_line(), law, duration_s=duration_s,
                               normalization=SpeedNormalization(design.model.normalization))


def window_mean(result, from_s):
    keep = result.time_s >= from_s
    assert np.all(np.isfinite(result.cross_track_m[keep]))
    return float(result.cross_track_m[keep].mean()), float(result.cross_track_m[keep].std())


@pytest.fixture(scope="module")
def model():
    return identified_model()


@pytest.fixture(scope="module")
def designs(model):
    design, margins = default_design(model)
    return design, margins


def test_default_design_carries_the_trim_and_keeps_one_period_of_delay_margin(designs):
    design, margins = designs
    assert design.augmentation is not None and design.augmentation.names == (Disturbance.RUDDER_TRIM.value,)
    assert margins.closed_loop_stable
    assert margins.delay_margin_s >= GNC_PERIOD_S
    assert loop_margins(design).delay_margin_s == pytest.approx(margins.delay_margin_s)


def test_default_design_file_loads_with_its_anti_windup(model, tmp_path):
    model_file = save_model(tmp_path / "model.yaml", model)
    assert tool.main([str(model_file), "-o", str(tmp_path / "controller.yaml")]) == 0
    loaded = load_controller(tmp_path / "controller.yaml")
    assert loaded.augmentation is not None and loaded.augmentation.names == ("rudder_trim",)
    assert loaded.augmentation.settle_steps > 0
    assert loaded.rudder_stop_rad == pytest.approx(math.radians(25.0))
    assert np.all(np.isfinite(loaded.augmentation.step_limit))


def test_augmentation_without_the_anti_windup_keys_still_loads(designs):
    data = designs[0].augmentation.to_dict()
    for key in ("step_limit", "settle_steps"):
        del data[key]
    data["rudder_angle_freeze_rad"] = math.radians(20.0)  # a key earlier versions wrote: ignored
    old = Augmentation.from_dict(data)
    assert old.settle_steps == 0 and np.all(np.isinf(old.step_limit))


def settled(design):
    """A controller past its settling after the start (the disturbance estimates free to move)."""
    controller = LqgController(design)
    for _ in range(design.augmentation.settle_steps):
        controller.step(np.zeros(3))
    return controller


def test_a_saturated_step_keeps_estimating_the_trim(designs):
    design = designs[0]
    controller = settled(design)
    far = controller.step(np.array([5.0, 0.0, math.radians(2.0)]))
    assert far.saturated and not far.disturbances_frozen
    assert controller.disturbance_estimates["rudder_trim"] != 0.0
    assert far.moved_rudder_rate_rad_s == far.rudder_rate_rad_s  # mid-travel: the command moves the rudder


def test_at_the_stop_the_estimate_propagates_with_the_rate_that_moved_the_rudder(designs):
    design = designs[0]
    stop = design.rudder_stop_rad
    controller = settled(design)
    y = np.array([-5.0, 0.0, stop])  # far to starboard of the line with the rudder hard over to port
    into_stop = controller.step(y)
    assert into_stop.rudder_rate_rad_s > 0 and into_stop.moved_rudder_rate_rad_s == 0.0
    prior = controller.x_hat.copy()
    controller.command_sent(into_stop.rudder_rate_rad_s)  # the command sent propagates as the rate it moves
    np.testing.assert_array_equal(controller.x_hat, prior)
    just_short = settled(design).step(np.array([-5.0, 0.0, stop - math.radians(1.0)]))
    assert just_short.moved_rudder_rate_rad_s == pytest.approx(math.radians(1.0) / design.model.dt_s)


def test_trim_estimate_freezes_after_a_hold_and_a_reset(designs):
    design = designs[0]
    controller = settled(design)
    moving = [controller.step(np.array([0.0, 0.0, math.radians(2.0)])) for _ in range(5)]
    assert not moving[-1].disturbances_frozen
    trim = controller.disturbance_estimates["rudder_trim"]
    assert trim != 0.0
    assert abs(trim) <= 5 * design.augmentation.step_limit[0] + 1e-12
    assert controller.step(np.array([0.0, 0.0, math.radians(2.0)]), hold=True).disturbances_frozen
    for _ in range(design.augmentation.settle_steps):
        assert controller.step(np.array([0.0, 0.0, math.radians(2.0)])).disturbances_frozen
    assert controller.disturbance_estimates["rudder_trim"] == trim
    assert not controller.step(np.array([0.0, 0.0, math.radians(2.0)])).disturbances_frozen
    trim = controller.disturbance_estimates["rudder_trim"]
    controller.reset(keep=("rudder_trim",))  # a new line: the base estimates restart, the kept trim waits for them
    assert controller.step(np.array([0.0, 0.0, math.radians(2.0)])).disturbances_frozen
    assert controller.disturbance_estimates["rudder_trim"] == trim


def test_trim_step_of_3_deg_is_removed_to_within_2_cm(designs):
    """Mean over seeds 1-3 of the offset from 50 s after the step (the mean of one 100 s window still carries
    about 0.015 m of the slow GPS error, which the controller follows)."""
    offsets = [window_mean(run(designs[0], seed=seed, duration_s=400.0, trim_at_s=150.0, trim_rad=math.radians(3.0)),
                           200.0)[0] for seed in (1, 2, 3)]
    assert abs(float(np.mean(offsets))) <= 0.02, f"offsets {np.round(offsets, 3).tolist()} m over 200-400 s after a " \
        "3 deg trim step at 150 s"


def test_without_the_trim_state_the_trim_step_leaves_an_offset(model, designs):
    base = designs[0]
    plain = design_controller(model, cross_track_max=base.weights.output_max[0], rudder_rate_max_rad_s=RATE,
                              rudder_angle_max=base.weights.output_max[2], form=base.form)
    offset, _ = window_mean(run(plain, seed=1, trim_at_s=150.0, trim_rad=math.radians(3.0)), 200.0)
    assert offset > 0.1


@pytest.mark.parametrize("seed", [1, 2])
def test_cross_current_of_0_1_mps_is_removed_to_within_2_cm(designs, seed):
    offset, _ = window_mean(run(designs[0], seed=seed, current_north_mps=0.1), 60.0)
    assert abs(offset) <= 0.02, f"seed {seed}: offset {offset:+.3f} m over 60-300 s in a 0.1 m/s cross current"


def test_trolling_offset_within_1_cm(designs):
    """Over 60-600 s: the mean of a 240 s window still carries about 0.01 m of the slow GPS error."""
    offsets = [window_mean(run(designs[0], seed=seed, duration_s=600.0), 60.0)[0] for seed in (1, 2)]
    assert abs(float(np.mean(offsets))) <= 0.01, f"offsets {offsets}"


def test_no_windup_on_the_demo_model_from_5_m():
    """The demo's model, 5 m off: the trim used to wind up at the stops (STE std 1.9 m, a 90 s limit cycle)."""
    design, margins = default_design(load_model(WINDUP_MODEL))
    assert margins.delay_margin_s >= GNC_PERIOD_S
    mean, std = window_mean(run(design, seed=21, duration_s=360.0, start_m=5.0), 40.0)
    assert std < 0.25, f"STE std {std:.3f} m after a 5 m approach"
    assert abs(mean) <= 0.02, f"STE mean {mean:+.3f} m after a 5 m approach"
