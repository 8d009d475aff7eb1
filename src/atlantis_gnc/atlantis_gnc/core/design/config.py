"""The design configuration file: the robust acceptance criteria, the perturbation set, the observer and its noise.

``params/design/design.yaml`` (installed as share/atlantis_gnc/params/design/design.yaml;
``atlantis-design --config`` takes another)::

    format: atlantis_gnc/design_config
    version: 1
    observer: okid                 # okid: OKID's G, the paper's observer (eq. 31); kalman: designed (.observer)
    refuse: [kalman]               # observers whose designs are refused (exit 2) when they miss the criteria
    criteria: {min_disk_margin: 0.5, max_peak_sensitivity: 2.0}
    perturbations: {rudder_gains: [0.6, 1.4], yaw_lag_factors: [0.5, 1.5], extra_latencies_s: [0.0, 0.04, 0.06],
                    speeds_mps: [1.0, 1.5, 2.5, 3.0, 3.5], modelled_latency_s: 0.02, reference_speed_mps: 2.0,
                    frequency_points: 600}
    kalman:
      rudder_angle_max_rad: 0.174533     # Bryson delta_max of designs with the Kalman observer, rad
      cross_track_max_grid_m: [...]      # the y_max searched, tightest first: the first meeting every check
      gps_error_state: false             # the GPS-error (Gauss-Markov) state in the Kalman design (.observer)
      gps_error_limit_m: 2.0             # its estimate's clamp, m
      noise: {gps_white_m: 0.1, ...}     # .observer.ObserverNoise fields (SI units)

Every section is optional (the defaults are the dataclasses'); an unknown
key, a value of the wrong type or out of range raises
:class:`DesignConfigError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..common import DesignError, ModelFileError, read_versioned_yaml
from .observer import ObserverNoise
from .robustness import PerturbationSet, RobustnessCriteria

__all__ = ["DesignConfig", "KalmanSettings", "DesignConfigError", "load_design_config", "design_config_from_dict",
           "DESIGN_CONFIG_FORMAT", "DESIGN_CONFIG_VERSION", "OBSERVERS"]

DESIGN_CONFIG_FORMAT = "atlantis_gnc/design_config"
DESIGN_CONFIG_VERSION = 1
OBSERVERS = ("okid", "kalman")
"""okid: the identified G (the paper's observer); kalman: the gain designed from the noise (:mod:`.observer`)."""
_TOP_KEYS = frozenset({"format", "version", "observer", "refuse", "criteria", "perturbations", "kalman"})


class DesignConfigError(ModelFileError):
    """A design configuration that cannot be used: the message names the file and the key."""


def _default_grid() -> tuple[float, ...]:
    return (0.05, 0.075, 0.1, 0.15, 0.2, 0.3, 0.5, 0.8, 1.0)


@dataclass(frozen=True)
class KalmanSettings:
    """Designs with the Kalman observer: their Bryson delta_max (rad), the y_max searched (m), the noise, and
    whether the observer carries the GPS-error state (clamped to +-gps_error_limit_m)."""

    rudder_angle_max_rad: float = math.radians(10.0)
    cross_track_max_grid_m: tuple[float, ...] = field(default_factory=_default_grid)
    noise: ObserverNoise = ObserverNoise()
    gps_error_state: bool = False
    gps_error_limit_m: float = 2.0

    def __post_init__(self) -> None:
        if not isinstance(self.gps_error_state, bool):
            raise DesignError(f"gps_error_state must be true or false; found {self.gps_error_state!r}")
        if not (math.isfinite(self.gps_error_limit_m) and self.gps_error_limit_m > 0):
            raise DesignError(f"gps_error_limit_m must be finite and positive; found {self.gps_error_limit_m!r}")
        if not self.rudder_angle_max_rad > 0:
            raise DesignError(f"rudder_angle_max_rad must be positive (inf: no cost); found {self.rudder_angle_max_rad!r}")
        grid = tuple(float(v) for v in self.cross_track_max_grid_m)
        if not grid or any(not (math.isfinite(v) and v > 0) for v in grid):
            raise DesignError(f"cross_track_max_grid_m must be finite positive numbers; found {list(grid)}")
        object.__setattr__(self, "cross_track_max_grid_m", tuple(sorted(grid)))


@dataclass(frozen=True)
class DesignConfig:
    """The design configuration (see the module notes)."""

    observer: str = "okid"
    refuse: tuple[str, ...] = ("kalman",)
    criteria: RobustnessCriteria = RobustnessCriteria()
    perturbations: PerturbationSet = PerturbationSet()
    kalman: KalmanSettings = KalmanSettings()

    def __post_init__(self) -> None:
        if self.observer not in OBSERVERS:
            raise DesignError(f"observer must be one of {list(OBSERVERS)}; found {self.observer!r}")
        refuse = tuple(self.refuse)
        if any(r not in OBSERVERS for r in refuse):
            raise DesignError(f"refuse must list observers of {list(OBSERVERS)}; found {list(refuse)}")
        object.__setattr__(self, "refuse", refuse)

    def refuses(self, observer: str) -> bool:
        """Whether a design with `observer` that misses the criteria is refused (not only reported)."""
        return observer in self.refuse

    def describe(self) -> list[str]:
        """The configuration as the design tool prints it."""
        c, p, k = self.criteria, self.perturbations, self.kalman
        return [
            f"criteria: disk margin >= {c.min_disk_margin:g}, Ms <= {c.max_peak_sensitivity:g} on every case; "
            f"refused when missed: {', '.join(self.refuse) or 'none'}",
            f"cases: identified; rudder x{', x'.join(f'{g:g}' for g in p.rudder_gains)}; yaw lag "
            f"x{', x'.join(f'{f:g}' for f in p.yaw_lag_factors)}; latency "
            f"{', '.join(f'{1000 * t:.0f}' for t in p.extra_latencies_s)} ms; speeds "
            f"{', '.join(f'{v:g}' for v in p.speeds_mps)} m/s (each beside {1000 * p.modelled_latency_s:.0f} ms; "
            f"lag identified at {p.reference_speed_mps:g} m/s)",
            f"kalman: delta_max {math.degrees(k.rudder_angle_max_rad):g} deg, cross-track maxima searched "
            f"{list(k.cross_track_max_grid_m)} m, GPS-error state "
            f"{f'on (clamped to {k.gps_error_limit_m:g} m)' if k.gps_error_state else 'off'}, noise "
            + ", ".join(f"{f.name} {getattr(k.noise, f.name):g}" for f in dataclasses.fields(ObserverNoise)),
        ]


def _section(path: str, key: str, data: Any, cls: type[Any], *, tuples: tuple[str, ...] = (),
             bools: tuple[str, ...] = ()) -> Any:
    if data is None:
        return cls()
    if not isinstance(data, Mapping):
        raise DesignConfigError(f"{path}: '{key}' must be a mapping; found {type(data).__name__}")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(str(k) for k in data if k not in known)
    if unknown:
        raise DesignConfigError(f"{path}: '{key}' has unknown keys {unknown}; known: {sorted(known)}")
    values: dict[str, Any] = {}
    for name, value in data.items():
        if name in tuples:
            if not isinstance(value, list):
                raise DesignConfigError(f"{path}: {key}.{name} must be a list; found {value!r}")
            value = tuple(value)
            if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
                raise DesignConfigError(f"{path}: {key}.{name} must be numbers; found {list(value)}")
        elif name in bools:
            if not isinstance(value, bool):
                raise DesignConfigError(f"{path}: {key}.{name} must be true or false; found {value!r}")
        elif name == "frequency_points":
            if isinstance(value, bool) or not isinstance(value, int):
                raise DesignConfigError(f"{path}: {key}.{name} must be an integer; found {value!r}")
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DesignConfigError(f"{path}: {key}.{name} must be a number; found {value!r}")
        values[str(name)] = value
    try:
        return cls(**values)
    except DesignError as exc:
        raise DesignConfigError(f"{path}: {key}: {exc}") from exc


def design_config_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> DesignConfig:
    """A DesignConfig from a configuration file's mapping (format and version already checked)."""
    unknown = sorted(str(k) for k in data if k not in _TOP_KEYS)
    if unknown:
        raise DesignConfigError(f"{source}: unknown keys {unknown}; known: {sorted(_TOP_KEYS)}")
    criteria = _section(source, "criteria", data.get("criteria"), RobustnessCriteria)
    perturbations = _section(source, "perturbations", data.get("perturbations"), PerturbationSet,
                             tuples=("rudder_gains", "yaw_lag_factors", "extra_latencies_s", "speeds_mps"))
    kalman_data = data.get("kalman")
    if kalman_data is not None and not isinstance(kalman_data, Mapping):
        raise DesignConfigError(f"{source}: 'kalman' must be a mapping; found {type(kalman_data).__name__}")
    kalman_data = dict(kalman_data or {})
    noise = _section(source, "kalman.noise", kalman_data.pop("noise", None), ObserverNoise)
    settings = _section(source, "kalman", kalman_data, KalmanSettings, tuples=("cross_track_max_grid_m",),
                        bools=("gps_error_state",))
    settings = dataclasses.replace(settings, noise=noise)
    observer = data.get("observer", "okid")
    refuse = data.get("refuse", ["kalman"])
    if not isinstance(refuse, list):
        raise DesignConfigError(f"{source}: 'refuse' must be a list of observers; found {refuse!r}")
    try:
        return DesignConfig(observer=observer, refuse=tuple(refuse), criteria=criteria, perturbations=perturbations,
                            kalman=settings)
    except DesignError as exc:
        raise DesignConfigError(f"{source}: {exc}") from exc


def load_design_config(path: str | os.PathLike[str]) -> DesignConfig:
    """Read a design configuration file (see the module notes).

    Raises
    ------
    DesignConfigError
        When the file cannot be read or is not a design configuration (naming the file and the key);
        ModelFileError from the versioned reader for a wrong format or version.
    """
    data = read_versioned_yaml(path, file_format=DESIGN_CONFIG_FORMAT, version=DESIGN_CONFIG_VERSION)
    return design_config_from_dict(data, source=os.fspath(path))
