"""The design configuration: the shipped file holds the acceptance criteria and the perturbation set;
atlantis-design prints them with every case's disk margin and Ms, designs the Kalman observer when asked, refuses
(exit 2) a design that misses the criteria with an observer the file says to refuse, and reports the others."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from atlantis_gnc.core.control import load_controller
from atlantis_gnc.core.design import (
    DesignConfig,
    DesignConfigError,
    KalmanSettings,
    ObserverNoise,
    PerturbationSet,
    RobustnessCriteria,
    load_design_config,
)
from atlantis_gnc.tools import design as tool

ROOT = Path(__file__).resolve().parents[3]
SHIPPED = ROOT / "params" / "design" / "design.yaml"
BENCH_MODEL = ROOT / "bench" / "bench_control_model.yaml"


def _write(tmp_path: Path, content: dict[str, object], name: str = "design.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"format": "atlantis_gnc/design_config", "version": 1, **content}))
    return path


def _quick(tmp_path: Path, **top: object) -> Path:
    """The shipped configuration with a coarse grid and fewer cases (the same kinds), for fast tool runs."""
    data = yaml.safe_load(SHIPPED.read_text())
    data["perturbations"].update(frequency_points=200, extra_latencies_s=[0.06], speeds_mps=[1.0, 3.5])
    data.update(top)
    return _write(tmp_path, {k: v for k, v in data.items() if k not in ("format", "version")})


def test_the_shipped_configuration_holds_the_issues_criteria_and_cases() -> None:
    config = load_design_config(SHIPPED)
    assert config.criteria == RobustnessCriteria(min_disk_margin=0.5, max_peak_sensitivity=2.0)
    p = config.perturbations
    assert (p.rudder_gains, p.yaw_lag_factors, p.extra_latencies_s) == ((0.6, 1.4), (0.5, 1.5), (0.0, 0.04, 0.06))
    assert min(p.speeds_mps) == 1.0 and max(p.speeds_mps) == 3.5
    assert config.observer == "kalman" and config.refuses("kalman") and not config.refuses("okid")
    assert isinstance(config.kalman.noise, ObserverNoise) and config.kalman.noise.input_noise_rad_s > 0
    assert len(PerturbationSet().cases()) == 1 + 2 + 2 + 3 + 5
    assert any("disk margin >= 0.5, Ms <= 2" in line for line in config.describe())


def test_an_empty_configuration_is_the_defaults(tmp_path: Path) -> None:
    assert load_design_config(_write(tmp_path, {})) == DesignConfig()
    assert DesignConfig().kalman == KalmanSettings()


@pytest.mark.parametrize(("content", "match"), [
    ({"observer": "luenberger"}, r"observer must be one of \['okid', 'kalman'\]"),
    ({"refuse": "kalman"}, "'refuse' must be a list"),
    ({"extra": 1}, r"unknown keys \['extra'\]"),
    ({"criteria": {"min_disk_margin": "half"}}, "criteria.min_disk_margin must be a number"),
    ({"criteria": {"max_peak_sensitivity": 0.5}}, "max_peak_sensitivity must be at least 1"),
    ({"criteria": {"min_dm": 0.5}}, r"'criteria' has unknown keys \['min_dm'\]"),
    ({"perturbations": {"rudder_gains": 1.4}}, "perturbations.rudder_gains must be a list"),
    ({"perturbations": {"speeds_mps": [0.0, 2.0]}}, "speeds_mps must be finite positive numbers"),
    ({"perturbations": {"frequency_points": 10}}, "frequency_points must be an integer >= 50"),
    ({"kalman": {"noise": {"gps_white_m": -0.1}}}, "gps_white_m must be finite and >= 0"),
    ({"kalman": {"cross_track_max_grid_m": []}}, "cross_track_max_grid_m must be finite positive numbers"),
    ({"kalman": []}, "'kalman' must be a mapping"),
])
def test_a_bad_configuration_is_refused_naming_the_file_and_the_key(tmp_path: Path, content: dict[str, object],
                                                                    match: str) -> None:
    with pytest.raises(DesignConfigError, match=match) as info:
        load_design_config(_write(tmp_path, content, "mine.yaml"))
    assert "mine.yaml" in str(info.value)


def test_a_wrong_format_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "other.yaml"
    path.write_text("format: atlantis_gnc/model\nversion: 1\n")
    with pytest.raises(Exception, match="other.yaml"):
        load_design_config(path)


def test_the_tool_designs_the_kalman_observer_prints_every_case_and_the_papers_beside_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "kalman.yaml"
    code = tool.main([str(BENCH_MODEL), "-o", str(out), "--observer", "kalman", "--config", str(_quick(tmp_path)),
                      "--cross-track-max-m", "0.3", "--return-from-m"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "kalman observer" in text and "rudder x1.4:" in text and "robust criteria" in text and ": meets" in text
    assert "the paper's observer (OKID's G) with the same K" in text
    design = load_controller(out)
    provenance = {**design.model.provenance, **design.provenance}  # a loaded file keeps it with its model
    robust = provenance["robustness"]
    assert robust["observer"] == "kalman" and robust["meets_criteria"] is True
    assert robust["worst_disk_margin"] >= 0.5 and robust["worst_peak_sensitivity"] <= 2.0
    assert provenance["observer"] == "kalman"


def test_the_tool_reports_the_papers_observer_and_refuses_it_only_when_the_file_says(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = [str(BENCH_MODEL), "--observer", "okid", "--cross-track-max-m", "0.3", "--return-from-m"]
    code = tool.main([*args, "-o", str(tmp_path / "okid.yaml"), "--config", str(_quick(tmp_path))])
    text = capsys.readouterr().out
    assert code == 0 and "robust criteria (disk margin >= 0.5, Ms <= 2): DOES NOT meet" in text
    loaded = load_controller(tmp_path / "okid.yaml")
    assert {**loaded.model.provenance, **loaded.provenance}["robustness"]["meets_criteria"] is False
    strict = _quick(tmp_path, refuse=["okid", "kalman"])
    code = tool.main([*args, "-o", str(tmp_path / "refused.yaml"), "--config", str(strict)])
    captured = capsys.readouterr()
    assert code == 2 and "misses the robust criteria" in captured.err and not (tmp_path / "refused.yaml").exists()
