"""The large-signal check: back to the line from metres off it, against the rate limit and the rudder stops."""


import pytest

from atlantis_gnc.core.control import design_controller, load_controller
from atlantis_gnc.core.design import DEFAULT_STARTS_M, loop_margins, returns_from
from atlantis_gnc.core.model import Normalization, save_model
from atlantis_gnc.tools import design as tool
from harness.gnc_systems import boat_model, with_kalman_gain

RATE = 0.4363


@pytest.fixture(scope="module")
def model():
    return with_kalman_gain(boat_model(damping=0.0).replace(normalization=Normalization.EXACT))


def design(model, y_max_m):
    return design_controller(model, cross_track_max=tool.normalized_cross_track_max(y_max_m, 2.0, model.normalization),
                             rudder_rate_max_rad_s=RATE)


def test_a_design_with_its_margin_can_still_limit_cycle_from_metres_off_and_a_looser_one_comes_back(model):
    tight, loose = design(model, 0.1), design(model, 0.2)
    assert loop_margins(tight).delay_margin_s >= 0.2  # the linear check passes it
    near, mid, far = returns_from(tight, governor=None)  # the LQR alone
    assert near.returned and near.tail_max_m < 0.05  # from 2 m the rate limit is not reached for long
    assert not mid.returned and mid.tail_max_m > 2.0 and not far.returned  # from 5 and 10 m: a limit cycle of metres
    assert "NOT back" in mid.describe() and mid.start_m == 5.0 and far.start_m == 10.0
    assert all(r.returned for r in returns_from(loose, DEFAULT_STARTS_M, governor=None))
    assert all(r.returned and r.tail_max_m < 0.05 for r in returns_from(tight))  # through the governor (the default)


@pytest.mark.e2e  # the design tool end to end
def test_the_design_tool_refuses_a_design_that_does_not_come_back_unless_forced(model, tmp_path, capsys):
    model_file = save_model(tmp_path / "model.yaml", model)
    out = tmp_path / "c.yaml"
    alone = ["--observer", "okid", "--cross-track-max-m", "0.1", "--disturbances", "none",
             "--no-governor"]  # the paper's observer (no robust criteria), checked with the LQR alone
    assert tool.main([str(model_file), "-o", str(out), *alone]) == 2
    err = capsys.readouterr().err
    assert "does not come back to the line from" in err and "limit cycle the linear margins do not show" in err
    assert not out.exists()
    assert tool.main([str(model_file), "-o", str(out), *alone, "--force"]) == 0
    assert max(load_controller(out).model.provenance["large_signal_return"]["tail_max_m"].values()) > 0.5
    assert tool.main([str(model_file), "-o", str(out), *alone, "--return-from-m"]) == 0  # no starts: not checked
    capsys.readouterr()
    assert tool.main([str(model_file), "-o", str(out), "--observer", "okid", "--cross-track-max-m", "0.1",
                      "--disturbances", "none"]) == 0
    assert "reference governor): from 2 m: 0.00 m at the end (back)" in capsys.readouterr().out  # the default check
    assert load_controller(out).model.provenance["large_signal_return"]["governor"] is True


@pytest.mark.e2e  # the design tool end to end
def test_the_papers_observers_y_max_is_the_smallest_that_also_comes_back(model, tmp_path, capsys):
    model_file = save_model(tmp_path / "model.yaml", model)
    out = tmp_path / "c.yaml"
    assert tool.main([str(model_file), "-o", str(out), "--observer", "okid", "--min-cross-track-max-m", "0",
                      "--disturbances", "none", "--no-governor"]) == 0
    text = capsys.readouterr().out
    chosen = float(text.split("y_max ")[1].split(" m")[0])
    assert "and coming back from 2, 5, 10 m" in text and "from 10 m:" in text
    for y in [v for v in tool.MARGIN_GRID_M if v <= chosen]:
        d = design(model, y)
        kept = loop_margins(d).delay_margin_s >= 0.2 and tool.steers_toward_line(d)
        back = all(r.returned for r in returns_from(d, governor=None))
        assert (kept and back) == (y == chosen), y  # nothing smaller passes both; the chosen one does
    assert any(loop_margins(design(model, y)).delay_margin_s >= 0.2 for y in tool.MARGIN_GRID_M if y < chosen)
    assert all(v <= 0.5 for v in load_controller(out).model.provenance["large_signal_return"]["tail_max_m"].values())
    # through the governor (the default) the smallest y_max keeping the margin comes back: a tighter choice
    assert tool.main([str(model_file), "-o", str(out), "--observer", "okid", "--disturbances", "none",
                      "--min-cross-track-max-m", "0"]) == 0
    governed = float(capsys.readouterr().out.split("y_max ")[1].split(" m")[0])
    def tool_design(y):  # the tool's form
        return tool.design_family(model, kind=tool.ControllerKind.LQG, design_speed_mps=2.0, rudder_rate_max_rad_s=RATE,
                                  cross_track_max_m=(y,), form=tool.DEFAULT_FORM)[0][1]
    assert governed < chosen and governed == min(y for y in tool.MARGIN_GRID_M if loop_margins(tool_design(y)).delay_margin_s
                                                 >= 0.2 and tool.steers_toward_line(tool_design(y)))
