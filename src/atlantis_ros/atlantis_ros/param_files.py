"""Which sections of a node's ``--params-file`` files apply to it, by rcl's rules, and what a rename drops.

A ROS parameter file keys its sections by node name, with wildcards:
``/**/recorder`` (a node called recorder in any namespace), ``/atlantis/*``
(any node in /atlantis), ``/**`` (every node); a key without a leading ``/``
is taken from the root. rcl gives a node the sections whose key matches its
fully qualified name, so ``-r __node:=recorder2`` leaves a file keyed
``/**/recorder`` unmatched and the node starts on defaults, ``use_sim_time``
included. :func:`dropped_by_rename` finds those sections: the nodes take them
(and log that they did) rather than starting silently on defaults.

Pure (PyYAML, no rclpy); the node side is in :mod:`atlantis_ros.params`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

__all__ = ["params_files_in", "key_matches", "ParamsFileError", "RenamedParameters", "dropped_by_rename",
           "ROS_PARAMETERS"]

ROS_PARAMETERS = "ros__parameters"


class ParamsFileError(ValueError):
    """A ``--params-file`` that cannot be read as a ROS parameter file: the file and what was wrong."""


def params_files_in(argv: Sequence[str]) -> list[Path]:
    """The ``--params-file`` files of the ROS arguments in `argv` (after ``--ros-args``, up to ``--``), in order."""
    files: list[Path] = []
    in_ros_args = False
    items = iter(argv)
    for item in items:
        if item == "--ros-args":
            in_ros_args = True
        elif item == "--":
            in_ros_args = False
        elif in_ros_args and item == "--params-file":
            path = next(items, None)
            if path is not None:
                files.append(Path(path))
    return files


def _key_pattern(key: str) -> re.Pattern[str]:
    tokens = ("/" + key.lstrip("/")).split("/")[1:]
    parts = []
    for token in tokens:
        if token == "**":
            parts.append(r"(?:/[^/]+)*")
        elif token == "*":
            parts.append(r"/[^/]+")
        else:
            parts.append("/" + re.escape(token))
    return re.compile("".join(parts))


def key_matches(key: str, fully_qualified_name: str) -> bool:
    """Whether a parameter file's section `key` applies to the node `fully_qualified_name` (``/ns/name``)."""
    return _key_pattern(key).fullmatch(fully_qualified_name) is not None


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for name, value in tree.items():
        full = f"{prefix}{name}"
        if isinstance(value, Mapping):
            _flatten(f"{full}.", value, out)
        else:
            out[full] = value


def _sections(path: Path) -> dict[str, dict[str, Any]]:
    """{key: {parameter: value}} of the ROS parameter file `path` (nested names joined with '.')."""
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ParamsFileError(f"parameter file {path}: cannot be read as YAML ({' '.join(str(exc).split())})") from exc
    if not isinstance(doc, Mapping):
        raise ParamsFileError(f"parameter file {path}: expected a mapping of node names to sections, "
                              f"found {type(doc).__name__}")
    sections: dict[str, dict[str, Any]] = {}
    for key, section in doc.items():
        params = section.get(ROS_PARAMETERS) if isinstance(section, Mapping) else None
        if isinstance(params, Mapping):
            flat: dict[str, Any] = {}
            _flatten("", params, flat)
            sections[str(key)] = flat
    return sections


@dataclass(frozen=True)
class RenamedParameters:
    """What the files give the node under its own name, and what a rename left unmatched.

    `taken` holds the parameters of the sections that match the default name
    and not the actual one (later files and sections win, as in rcl), none
    when a section matches the actual name and not the default (the files
    address the renamed node themselves); `taken_from` names those sections as
    ``file: key``; `unmatched` the files none of whose sections matches either
    name.
    """

    taken: Mapping[str, Any]
    taken_from: tuple[str, ...]
    unmatched: tuple[Path, ...]


def dropped_by_rename(files: Sequence[Path], default_fqn: str, actual_fqn: str) -> RenamedParameters:
    """The sections of `files` that a node renamed from `default_fqn` to `actual_fqn` would lose.

    Raises ParamsFileError for a file that is not a ROS parameter file.
    """
    taken: dict[str, Any] = {}
    taken_from: list[str] = []
    unmatched: list[Path] = []
    addressed = False  # a section names the new name (and not the old): the user keyed the renamed node
    for path in files:
        sections = _sections(path)
        if not any(key_matches(k, actual_fqn) or key_matches(k, default_fqn) for k in sections):
            unmatched.append(path)
        for key, params in sections.items():
            old, new = key_matches(key, default_fqn), key_matches(key, actual_fqn)
            addressed = addressed or (new and not old)
            if old and not new:
                taken.update(params)
                taken_from.append(f"{path}: {key}")
    if addressed:
        return RenamedParameters({}, (), tuple(unmatched))
    return RenamedParameters(taken, tuple(taken_from), tuple(unmatched))
