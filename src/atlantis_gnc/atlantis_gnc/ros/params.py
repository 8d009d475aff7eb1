"""Parameters declared in one place, with type, unit, range, and validation on set."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ["ParameterSpec", "declare_parameters"]


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: name, default, description (with its unit), optional range.

    `read_only` parameters are fixed at start (files, interfaces); the others
    may be changed at run time and are checked against their range on set.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.low is not None and self.high is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(from_value=float(self.low), to_value=float(self.high), step=0.0)]
        return desc

    def check(self, value: Any) -> str | None:
        """None when `value` is acceptable, else the reason."""
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        if isinstance(self.default, float) and numeric and not math.isfinite(value):
            return f"{self.name} must be finite; found {value}"
        if self.low is not None and isinstance(value, (int, float)) and value < self.low:
            return f"{self.name} must be >= {self.low}; found {value}"
        if self.high is not None and isinstance(value, (int, float)) and value > self.high:
            return f"{self.name} must be <= {self.high}; found {value}"
        return None


def declare_parameters(node: Node, specs: Sequence[ParameterSpec]) -> dict[str, Any]:
    """Declare `specs` on `node`, check the values given at start, install the on-set check.

    Returns the values by name. Raises ValueError naming the first bad value.
    """
    by_name = {spec.name: spec for spec in specs}
    values: dict[str, Any] = {}
    for spec in specs:
        param = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        value = param.value
        if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        reason = spec.check(value)
        if reason:
            raise ValueError(f"parameter {reason}")
        values[spec.name] = value

    def on_set(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            spec = by_name.get(p.name)
            reason = spec.check(p.value) if spec else None
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values
