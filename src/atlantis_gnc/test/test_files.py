import numpy as np
import pytest
import yaml
from gnc_systems import boat_model

from atlantis_gnc.core.errors import ModelFileError
from atlantis_gnc.core.kinematic import discretize, normalized_kinematic_model
from atlantis_gnc.core.lqg import ControllerKind, design_controller, load_controller, save_controller
from atlantis_gnc.core.statespace import load_model, save_model


def with_observer(model):
    return model.replace(g=-0.5 * np.linalg.pinv(model.c))


def test_model_round_trip(tmp_path):
    model = with_observer(boat_model(damping=0.05)).replace(
        output_names=("y_n", "psi_n", "delta"), normalization=1, provenance={"bags": ["a.mcap"], "p": np.int64(80)}
    )
    assert model.is_observer_stable()
    path = save_model(tmp_path / "model.yaml", model)
    loaded = load_model(path)
    for name in ("a", "b", "c", "d", "g"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(model, name))
    assert loaded.dt_s == model.dt_s and loaded.normalization == model.normalization
    assert loaded.output_names == model.output_names
    assert loaded.provenance == {"bags": ["a.mcap"], "p": 80}


def test_controller_round_trip(tmp_path):
    model = discretize(normalized_kinematic_model())
    design = design_controller(model, cross_track_max=0.025, rudder_rate_max_rad_s=0.4363, kind=ControllerKind.KINEMATIC_LQR)
    loaded = load_controller(save_controller(tmp_path / "c.yaml", design))
    np.testing.assert_array_equal(loaded.k, design.k)
    assert loaded.kind is ControllerKind.KINEMATIC_LQR
    assert loaded.weights == design.weights
    assert loaded.rudder_rate_limit_rad_s == design.rudder_rate_limit_rad_s


def _write(tmp_path, document):
    path = tmp_path / "model.yaml"
    path.write_text(yaml.safe_dump(document) if not isinstance(document, str) else document)
    return path


def _good(tmp_path):
    path = save_model(tmp_path / "good.yaml", with_observer(boat_model(damping=0.05)))
    return yaml.safe_load(path.read_text())


def test_missing_file(tmp_path):
    with pytest.raises(ModelFileError, match="cannot read the atlantis_gnc/model file"):
        load_model(tmp_path / "absent.yaml")


def test_not_yaml(tmp_path):
    with pytest.raises(ModelFileError, match="not valid YAML"):
        load_model(_write(tmp_path, "a: [1, 2\n"))


def test_wrong_format_and_version(tmp_path):
    doc = _good(tmp_path)
    with pytest.raises(ModelFileError, match="expected format 'atlantis_gnc/model'; found 'other'"):
        load_model(_write(tmp_path, {**doc, "format": "other"}))
    with pytest.raises(ModelFileError, match="expected atlantis_gnc/model version 1; found 7"):
        load_model(_write(tmp_path, {**doc, "version": 7}))


def test_missing_matrix(tmp_path):
    doc = _good(tmp_path)
    del doc["model"]["b"]
    with pytest.raises(ModelFileError, match="'model' is missing b"):
        load_model(_write(tmp_path, doc))


def test_wrong_shape(tmp_path):
    doc = _good(tmp_path)
    doc["model"]["c"] = doc["model"]["c"][:2] + [[1.0, 2.0]]
    with pytest.raises(ModelFileError, match="invalid model"):
        load_model(_write(tmp_path, doc))


def test_non_finite_matrix(tmp_path):
    doc = _good(tmp_path)
    doc["model"]["a"][1][1] = float("nan")
    with pytest.raises(ModelFileError, match=r"A must be finite; found nan at index \(1, 1\)"):
        load_model(_write(tmp_path, doc))


def test_unstable_observer(tmp_path):
    doc = _good(tmp_path)
    doc["model"]["g"] = (5.0 * np.array(doc["model"]["g"])).tolist()
    with pytest.raises(ModelFileError, match="A \\+ G C must be stable"):
        load_model(_write(tmp_path, doc))


def test_order_disagrees(tmp_path):
    doc = _good(tmp_path)
    doc["model"]["order"] = 3
    with pytest.raises(ModelFileError, match="order says 3 but A is 4x4"):
        load_model(_write(tmp_path, doc))


def test_controller_with_unstable_closed_loop(tmp_path):
    model = discretize(normalized_kinematic_model())
    design = design_controller(model, cross_track_max=0.025, rudder_rate_max_rad_s=0.4363, kind=ControllerKind.KINEMATIC_LQR)
    path = save_controller(tmp_path / "c.yaml", design)
    doc = yaml.safe_load(path.read_text())
    doc["controller"]["k"] = [[-1.0, 0.0, 0.0]]
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelFileError, match="closed loop A - B K is not stable"):
        load_controller(path)


def test_write_is_atomic(tmp_path):
    path = save_model(tmp_path / "m.yaml", boat_model(damping=0.05))
    assert [p.name for p in tmp_path.iterdir()] == ["m.yaml"]
    assert load_model(path).n_states == 4
