"""atlantis_ros.param_files: rcl's section keys, and what a node rename leaves unmatched."""

from __future__ import annotations

from pathlib import Path

import pytest

from atlantis_ros.param_files import ParamsFileError, dropped_by_rename, key_matches, params_files_in


@pytest.mark.parametrize(("key", "name", "matches"), [
    ("/**/recorder", "/atlantis/recorder", True),
    ("/**/recorder", "/recorder", True),
    ("/**/recorder", "/a/b/recorder", True),
    ("/**/recorder", "/atlantis/recorder2", False),
    ("/**", "/atlantis/anything", True),
    ("/atlantis/*", "/atlantis/recorder", True),
    ("/atlantis/*", "/boat1/recorder", False),
    ("recorder", "/recorder", True),
    ("recorder", "/atlantis/recorder", False),
    ("/atlantis/recorder", "/atlantis/recorder", True),
])
def test_section_keys_match_as_rcl_matches_them(key, name, matches):
    assert key_matches(key, name) is matches


def test_params_files_are_the_ros_arguments_ones_in_order():
    argv = ["recorder", "--params-file", "not-ros.yaml", "--ros-args", "-r", "__node:=rec2", "--params-file", "a.yaml",
            "-p", "x:=1", "--params-file", "b.yaml", "--", "--params-file", "c.yaml"]
    assert params_files_in(argv) == [Path("a.yaml"), Path("b.yaml")]


def _file(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


OWN = """/**/recorder:
  ros__parameters:
    output: bags/pass1
    flush:
      period_s: 0.25
"""
OVERLAY = """/**/recorder:
  ros__parameters:
    use_sim_time: true
    output: bags/pass2
/**/plant_sim:
  ros__parameters:
    use_sim_time: false
"""


def test_a_renamed_node_takes_the_sections_of_its_old_name_later_files_winning(tmp_path):
    files = [_file(tmp_path, "own.yaml", OWN), _file(tmp_path, "overlay.yaml", OVERLAY)]
    renamed = dropped_by_rename(files, "/atlantis/recorder", "/atlantis/rec2")
    assert renamed.taken == {"output": "bags/pass2", "flush.period_s": 0.25, "use_sim_time": True}
    assert renamed.taken_from == (f"{files[0]}: /**/recorder", f"{files[1]}: /**/recorder")
    assert renamed.unmatched == ()


def test_a_section_for_the_new_name_means_the_files_address_the_renamed_node(tmp_path):
    files = [_file(tmp_path, "own.yaml", OWN + "/**/rec2:\n  ros__parameters:\n    output: mine\n")]
    renamed = dropped_by_rename(files, "/atlantis/recorder", "/atlantis/rec2")
    assert renamed.taken == {} and renamed.unmatched == ()


def test_a_wildcard_section_applies_under_both_names_and_is_not_taken_again(tmp_path):
    files = [_file(tmp_path, "all.yaml", "/**:\n  ros__parameters:\n    use_sim_time: true\n")]
    renamed = dropped_by_rename(files, "/atlantis/recorder", "/atlantis/rec2")
    assert renamed.taken == {} and renamed.unmatched == ()


def test_a_file_for_other_nodes_only_is_unmatched(tmp_path):
    files = [_file(tmp_path, "sim.yaml", "/**/plant_sim:\n  ros__parameters:\n    channel: x\n")]
    renamed = dropped_by_rename(files, "/atlantis/recorder", "/atlantis/recorder")
    assert renamed.unmatched == (files[0],) and renamed.taken == {}


@pytest.mark.parametrize(("text", "what"), [("[1, 2]", "expected a mapping"), ("a: [b", "cannot be read as YAML")])
def test_a_file_that_is_not_a_parameter_file_is_named_in_the_error(tmp_path, text, what):
    path = _file(tmp_path, "bad.yaml", text)
    with pytest.raises(ParamsFileError, match=what) as error:
        dropped_by_rename([path], "/atlantis/recorder", "/atlantis/rec2")
    assert str(path) in str(error.value)


def test_a_missing_file_is_named_in_the_error(tmp_path):
    with pytest.raises(ParamsFileError, match="missing.yaml"):
        dropped_by_rename([tmp_path / "missing.yaml"], "/atlantis/recorder", "/atlantis/rec2")
