"""Controller file version 2: form and augmentation round trip, version 1 still loads, and checks that never end in a traceback."""

import math

import numpy as np
import pytest
import yaml
from gnc_systems import boat_model, with_kalman_gain

from atlantis_gnc.core.disturbance import DisturbanceSpec
from atlantis_gnc.core.errors import ModelFileError
from atlantis_gnc.core.lqg import (
    ACTUATOR_RUDDER_RATE_LIMIT_RAD_S,
    ControllerKind,
    EstimatorForm,
    LqgController,
    design_controller,
    load_controller,
    save_controller,
)
from atlantis_gnc.core.normalization import Normalization


@pytest.fixture(scope="module")
def model():
    return with_kalman_gain(boat_model(damping=0.0).replace(normalization=Normalization.EXACT))


@pytest.fixture
def saved(model, tmp_path):
    design = design_controller(model, cross_track_max=0.05, rudder_rate_max_rad_s=0.4363, form=EstimatorForm.CURRENT,
                               disturbances=DisturbanceSpec())
    return design, save_controller(tmp_path / "c.yaml", design)


def _edit(path, change):
    doc = yaml.safe_load(path.read_text())
    change(doc)
    path.write_text(yaml.safe_dump(doc))
    return path


def test_round_trip_carries_form_and_augmentation(saved):
    design, path = saved
    loaded = load_controller(path)
    assert loaded.form is EstimatorForm.CURRENT and loaded.kind is ControllerKind.LQG
    assert loaded.augmentation.names == ("rudder_trim", "cross_track_drift")
    for name in ("b_d", "c_d", "g_d", "k_d", "limit", "walk_std", "innovation_std"):
        np.testing.assert_array_equal(getattr(loaded.augmentation, name), getattr(design.augmentation, name))
    # the same controller: same commands on the same measurements
    rng = np.random.default_rng(7)
    a, b = LqgController(design), LqgController(loaded)
    for _ in range(20):
        y = rng.standard_normal(3) * 0.01
        assert a.step(y).rudder_rate_rad_s == b.step(y).rudder_rate_rad_s
    assert yaml.safe_load(path.read_text())["version"] == 2


def test_version_1_files_still_load_as_the_predictor_form_without_disturbances(model, tmp_path):
    design = design_controller(model, cross_track_max=0.05, rudder_rate_max_rad_s=0.4363)
    path = save_controller(tmp_path / "v1.yaml", design)

    def to_v1(doc):
        doc["version"] = 1
        del doc["controller"]["form"], doc["controller"]["augmentation"]

    loaded = load_controller(_edit(path, to_v1))
    assert loaded.form is EstimatorForm.PREDICTOR and loaded.augmentation is None
    np.testing.assert_array_equal(loaded.k, design.k)


def test_unknown_version_names_the_versions_read(saved):
    _, path = saved
    with pytest.raises(ModelFileError, match="expected atlantis_gnc/controller version 1 or 2; found 3"):
        load_controller(_edit(path, lambda d: d.update(version=3)))


@pytest.mark.parametrize("weights", ["0.1", {"output_max": [0.1, "x", 1.0], "input_max": [0.4]}, {"output_max": [0.1]},
                                     {"output_max": [-1.0, 1.0, 1.0], "input_max": [0.4]}, [1, 2]])
def test_malformed_weights(saved, weights):
    _, path = saved
    with pytest.raises(ModelFileError, match="'weights' must be a mapping with output_max and input_max"):
        load_controller(_edit(path, lambda d: d["controller"].update(weights=weights)))


def test_rate_limit_beyond_the_actuator(saved):
    _, path = saved
    assert pytest.approx(math.radians(25.0), abs=1e-4) == ACTUATOR_RUDDER_RATE_LIMIT_RAD_S
    with pytest.raises(ModelFileError, match="at most the actuator's 0.4364 rad/s .*found 0.5"):
        load_controller(_edit(path, lambda d: d["controller"].update(rudder_rate_limit_rad_s=0.5)))
    with pytest.raises(ModelFileError, match="rudder_rate_limit_rad_s must be a number; found 'fast'"):
        load_controller(_edit(path, lambda d: d["controller"].update(rudder_rate_limit_rad_s="fast")))


@pytest.mark.parametrize(("where", "match"), [
    (lambda d: d["controller"]["k"][0].__setitem__(1, float("nan")), r"K must be finite; found nan at index \(0, 1\)"),
    (lambda d: d["controller"].update(rudder_rate_limit_rad_s=float("inf")), "rudder_rate_limit_rad_s must be positive; found inf"),
    (lambda d: d["controller"]["augmentation"]["g_d"][1].__setitem__(0, float("inf")), "g_d must be finite"),
    (lambda d: d["controller"]["augmentation"]["limit"].__setitem__(0, float("nan")), "limit must be finite"),
])
def test_non_finite_values(saved, where, match):
    _, path = saved
    with pytest.raises(ModelFileError, match=match):
        load_controller(_edit(path, where))


def test_bad_form_and_augmentation(saved):
    _, path = saved
    original = path.read_text()

    def _edit(path, change):  # each case from the saved file
        path.write_text(original)
        return globals()["_edit"](path, change)

    with pytest.raises(ModelFileError, match="controller form must be predictor or current; found 'smith'"):
        load_controller(_edit(path, lambda d: d["controller"].update(form="smith")))
    with pytest.raises(ModelFileError, match="'augmentation' is missing k_d"):
        load_controller(_edit(path, lambda d: d["controller"]["augmentation"].pop("k_d")))
    with pytest.raises(ModelFileError, match="'augmentation' must be a mapping; found list"):
        load_controller(_edit(path, lambda d: d["controller"].update(augmentation=[1])))
    with pytest.raises(ModelFileError, match="invalid augmentation: 'wind' is not a valid Disturbance"):
        load_controller(_edit(path, lambda d: d["controller"]["augmentation"].update(names=["wind", "rudder_trim"])))
    with pytest.raises(ModelFileError, match="augmentation b_d has 3 rows; the model needs 4"):
        load_controller(_edit(path, lambda d: d["controller"]["augmentation"].update(
            b_d=d["controller"]["augmentation"]["b_d"][:3])))


def test_unstable_augmented_estimator_is_refused(saved):
    _, path = saved
    def blow_up(doc):
        doc["controller"]["augmentation"]["g_d"] = (50.0 * np.array(doc["controller"]["augmentation"]["g_d"])).tolist()

    with pytest.raises(ModelFileError, match=r"the estimator A_a \+ G_a C_a is not stable"):
        load_controller(_edit(path, blow_up))
