"""Loop margins at the rudder-rate input, the latency model, and the design tool's refusals."""

import math

import control
import numpy as np
import pytest

from atlantis_gnc.core.common import DesignError
from atlantis_gnc.core.control import (
    DisturbanceSpec,
    EstimatorForm,
    design_controller,
    discretize,
    kinematic_model,
    load_controller,
)
from atlantis_gnc.core.design import returns_from
from atlantis_gnc.core.design.margins import (
    MarginError,
    controller_system,
    loop_margins,
    plant_with_latency,
    require_delay_margin,
)
from atlantis_gnc.core.model import Normalization, save_model
from atlantis_gnc.tools import design as tool
from harness.gnc_systems import boat_model, with_kalman_gain

RATE = 0.4363




@pytest.fixture(scope="module")
def model():
    plant = boat_model(damping=0.0).replace(normalization=Normalization.EXACT)
    return with_kalman_gain(plant)


def test_latency_split_is_the_exact_sampling_of_the_continuous_plant():
    continuous = kinematic_model(speed_mps=2.0)
    dt, tau = 0.2, 0.05
    sampled = discretize(continuous, dt)
    plant = plant_with_latency(sampled.a, sampled.b, sampled.c, sampled.d, dt_s=dt, latency_s=tau)
    n = 3
    # u(k-1) = 1 acts over [0, tau), then nothing: Gamma_0; u(k) = 1 over [tau, dt): Gamma_1
    gamma0 = discretize(continuous, dt - tau).a @ discretize(continuous, tau).b
    gamma1 = discretize(continuous, dt - tau).b
    np.testing.assert_allclose(np.asarray(plant.A)[:n, n:], gamma0, atol=1e-10)
    np.testing.assert_allclose(np.asarray(plant.B)[:n], gamma1, atol=1e-10)
    np.testing.assert_allclose(gamma0 + gamma1, sampled.b, atol=1e-10)
    with pytest.raises(DesignError, match=r"latency_s must be in \[0, 10 dt\] = \[0, 2\] s; found -0.1"):
        plant_with_latency(sampled.a, sampled.b, sampled.c, sampled.d, dt_s=dt, latency_s=-0.1)
    # beyond a period: whole periods are unit delays; the response is the same, one sample later
    later = plant_with_latency(sampled.a, sampled.b, sampled.c, sampled.d, dt_s=dt, latency_s=tau + dt)
    _, y0 = control.impulse_response(plant, T=np.arange(20) * dt)
    _, y1 = control.impulse_response(later, T=np.arange(20) * dt)
    np.testing.assert_allclose(np.asarray(y1)[..., 1:], np.asarray(y0)[..., :-1], atol=1e-12)


@pytest.mark.parametrize("form", list(EstimatorForm))
def test_delay_margin_is_the_delay_at_which_the_loop_goes_unstable(model, form):
    design = design_controller(model, cross_track_max=0.0125, rudder_rate_max_rad_s=RATE, form=form)
    margins = loop_margins(design, latency_s=0.02)
    assert margins.closed_loop_stable
    assert 0.02 < margins.delay_margin_s < 1.0

    def radius(extra_s: float) -> float:
        plant = plant_with_latency(model.a, model.b, model.c, model.d, dt_s=0.2, latency_s=0.02 + extra_s)
        closed = control.feedback(-(controller_system(design) * plant), 1)
        return float(np.max(np.abs(closed.poles())))

    assert radius(0.95 * margins.delay_margin_s) < 1.0 < radius(1.05 * margins.delay_margin_s)


def test_gain_margin_is_the_gain_at_which_the_loop_goes_unstable(model):
    design = design_controller(model, cross_track_max=0.0125, rudder_rate_max_rad_s=RATE)
    margins = loop_margins(design, latency_s=0.02)
    plant = plant_with_latency(model.a, model.b, model.c, model.d, dt_s=0.2, latency_s=0.02)
    loop = -(controller_system(design) * plant)

    def radius(gain: float) -> float:
        return float(np.max(np.abs(control.feedback(gain * loop, 1).poles())))

    assert radius(0.97 * margins.gain_margin) < 1.0 < radius(1.03 * margins.gain_margin)


def test_looser_designs_have_larger_delay_margins_and_refusal(model):
    tight = loop_margins(design_controller(model, cross_track_max=0.0025, rudder_rate_max_rad_s=RATE))
    loose = loop_margins(design_controller(model, cross_track_max=0.25, rudder_rate_max_rad_s=RATE))
    assert tight.delay_margin_s < loose.delay_margin_s
    with pytest.raises(MarginError, match=r"delay margin must be at least 0.2 s \(one GNC period\).*found 0\.\d+ s"):
        require_delay_margin(tight, minimum_s=0.2)
    assert require_delay_margin(tight, minimum_s=0.2, force=True) is tight
    assert require_delay_margin(loose, minimum_s=0.2) is loose


def test_design_tool_refuses_a_small_delay_margin_unless_forced(model, tmp_path, capsys):
    model_file = save_model(tmp_path / "model.yaml", model)
    out = tmp_path / "c.yaml"
    late = ["--observer", "okid",  # the paper's observer: no robust criteria refuse it first
            "--cross-track-max-m", "0.1", "--rudder-angle-max-deg", "inf", "--latency-s", "0.5"]  # a late rudder eats the delay margin
    assert tool.main([str(model_file), "-o", str(out), *late]) == 2
    assert "delay margin must be at least 0.2 s (one GNC period) with the modelled latency 0.5 s" in capsys.readouterr().err
    assert not out.exists()
    assert tool.main([str(model_file), "-o", str(out), *late, "--force"]) == 0
    assert load_controller(out).form is tool.DEFAULT_FORM


@pytest.mark.e2e  # the design tool end to end
def test_design_tool_default_y_max_is_the_smallest_keeping_the_margin_and_coming_back(model, tmp_path, capsys):
    model_file = save_model(tmp_path / "model.yaml", model)
    out = tmp_path / "c.yaml"
    # the paper's observer on the whole grid (its floor of 0.3 m is pinned below)
    assert tool.main([str(model_file), "-o", str(out), "--observer", "okid", "--family-dir", str(tmp_path / "fam"),
                      "--min-cross-track-max-m", "0", "--disturbances", "rudder_trim", "--rudder-angle-max-deg", "10"]) == 0
    text = capsys.readouterr().out
    chosen = float(text.split("y_max ")[1].split(" m")[0])
    spec = tool.default_disturbances(2.0)
    for y in [v for v in tool.MARGIN_GRID_M if v <= chosen]:
        d = tool.design_family(model, kind=tool.ControllerKind.LQG, design_speed_mps=2.0, rudder_rate_max_rad_s=math.radians(25),
                               cross_track_max_m=(y,), form=tool.DEFAULT_FORM, disturbances=spec,
                               rudder_angle_max_rad=math.radians(10.0))[0][1]
        kept = loop_margins(d).delay_margin_s >= 0.2 and tool.steers_toward_line(d) and all(
            r.returned for r in returns_from(d))
        assert kept == (y == chosen)  # nothing smaller keeps the margin and comes back (core.design.large_signal); this does
    saved = load_controller(out)
    assert saved.augmentation is not None and saved.augmentation.names == ("rudder_trim",)
    assert "DM" in text and (tmp_path / "fam" / "margins.png").stat().st_size > 10_000
    assert "margins" in (tmp_path / "fam" / "family.txt").read_text().splitlines()[0]


@pytest.mark.e2e  # the design tool end to end
def test_with_the_papers_observer_the_tool_considers_no_y_max_below_its_floor(model, tmp_path, capsys):
    model_file = save_model(tmp_path / "model.yaml", model)
    assert tool.main([str(model_file), "-o", str(tmp_path / "c.yaml"), "--observer", "okid"]) == 0
    chosen = float(capsys.readouterr().out.split("y_max ")[1].split(" m")[0])
    assert chosen >= tool.DEFAULT_MIN_CROSS_TRACK_MAX_M == 0.3


def test_a_controller_that_steers_away_from_the_line_is_refused(model, tmp_path, capsys):
    assert tool.steers_toward_line(design_controller(model, cross_track_max=0.05, rudder_rate_max_rad_s=RATE))
    flipped = model.replace(b=-model.b)  # rudder-rate sign reversed: the model says "port" where the boat goes starboard
    assert not tool.steers_toward_line(design_controller(flipped, cross_track_max=0.05, rudder_rate_max_rad_s=RATE))
    model_file = save_model(tmp_path / "flipped.yaml", flipped)
    assert tool.main([str(model_file), "-o", str(tmp_path / "c.yaml"), "--cross-track-max-m", "0.3", "--force"]) == 0
    assert tool.main([str(model_file), "-o", str(tmp_path / "d.yaml"), "--cross-track-max-m", "0.3"]) == 2
    assert "steers away from the line" in capsys.readouterr().err


def test_delay_margin_shrinks_one_for_one_with_the_latency(model):
    design = design_controller(model, cross_track_max=0.025, rudder_rate_max_rad_s=RATE, form=EstimatorForm.CURRENT,
                               disturbances=DisturbanceSpec())
    base = loop_margins(design, latency_s=0.02).delay_margin_s
    for latency in (0.1, 0.3):
        assert loop_margins(design, latency_s=latency).delay_margin_s == pytest.approx(base - (latency - 0.02), abs=0.01)


def test_margins_of_the_augmented_current_design(model):
    design = design_controller(model, cross_track_max=0.05, rudder_rate_max_rad_s=RATE, form=EstimatorForm.CURRENT,
                               disturbances=DisturbanceSpec())
    margins = loop_margins(design)
    assert margins.closed_loop_stable and margins.delay_margin_s > 0 and margins.gain_margin > 1
    assert "DM" in margins.describe()
