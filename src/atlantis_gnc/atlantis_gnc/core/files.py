"""Versioned YAML files: the one reader and writer of model and controller files.

A file is a mapping with ``format`` (what it holds), ``version`` (an integer)
and the content. Reading turns every failure (missing file, bad YAML, wrong
format or version, missing keys) into ModelFileError naming the file.
Writing goes through a temporary file and a rename, so a failed write never
leaves a partial file behind.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import ModelFileError

__all__ = ["read_versioned_yaml", "write_versioned_yaml", "require_keys", "yaml_safe"]


def read_versioned_yaml(path: str | os.PathLike[str], *, file_format: str, version: int) -> dict[str, Any]:
    """Read `path` and check that it is a `file_format` file of `version`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read the {file_format} file: {exc.strerror or exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ModelFileError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ModelFileError(f"{path}: expected a YAML mapping with format '{file_format}'; found {type(data).__name__}")
    if data.get("format") != file_format:
        raise ModelFileError(f"{path}: expected format '{file_format}'; found {data.get('format')!r}")
    if data.get("version") != version:
        raise ModelFileError(f"{path}: expected {file_format} version {version}; found {data.get('version')!r}")
    return data


def require_keys(path: str | os.PathLike[str], section: str, data: Any, keys: tuple[str, ...]) -> Mapping[str, Any]:
    """Check that `data` is a mapping with all `keys`; ModelFileError otherwise."""
    if not isinstance(data, Mapping):
        raise ModelFileError(f"{path}: '{section}' must be a mapping; found {type(data).__name__}")
    missing = [k for k in keys if k not in data]
    if missing:
        raise ModelFileError(f"{path}: '{section}' is missing {', '.join(missing)}")
    return data


def write_versioned_yaml(
    path: str | os.PathLike[str], content: Mapping[str, Any], *, file_format: str, version: int
) -> Path:
    """Write `content` under ``format`` and ``version`` atomically; return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    document = {"format": file_format, "version": version, **content}
    text = yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=120)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def yaml_safe(value: Any) -> Any:
    """Provenance as YAML-safe builtins (numpy scalars and arrays included)."""
    if isinstance(value, Mapping):
        return {str(k): yaml_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [yaml_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value
