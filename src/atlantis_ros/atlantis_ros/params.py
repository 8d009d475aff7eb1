"""Parameters declared in one place, with type, unit, range, and the same checks at start and on set.

Every parameter is either live (a set is checked as at start, by its range and
by the node's own cross-checks, and applied from the node's next step) or
read-only, with the reason in its description ("read-only: the bus is opened
at start"). rclpy refuses a set of a read-only parameter. A set of live ones
goes as ros2/demos shows (`demo_nodes_py/parameters/set_parameters_callback.py`):
the on-set callback checks it (types, ranges, then the node's `check`, which
raises ValueError to refuse and changes nothing); once rclpy has taken the
values, the post-set callback updates the values dict and calls the node's
`apply`, which puts them in force. One type rule holds at start and on set: an
integer where a double is declared is taken as that double (a pre-set
callback converts it before rclpy checks the descriptor's type), so a file
value that starts a node is also accepted by ``ros2 param set``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from .param_files import dropped_by_rename, params_files_in

__all__ = ["ParameterSpec", "ParameterError", "declare_parameters", "CheckParameters", "ApplyParameters", "READ_ONLY",
           "with_read_only_reason", "renamed_node_parameters"]

USE_SIM_TIME = "use_sim_time"

READ_ONLY = "read-only:"
"""How the description of every read-only parameter gives its reason: `(read-only: the bus is opened at start)`."""

CheckParameters = Callable[[dict[str, Any], frozenset[str]], None]
"""`check(values, changed)`: the node's cross-checks of a set, in the on-set callback, without side effects.

`values` holds every parameter (the new ones merged in), `changed` the names
set. It raises ValueError (the reason, returned to the caller) to refuse the
set; it changes nothing either way.
"""

ApplyParameters = Callable[[dict[str, Any], frozenset[str]], None]
"""`apply(values, changed)`: the change itself, in the post-set callback, once the set is taken.

`values` is the node's values dict, already updated; `changed` the names set.
It puts them in force from the node's next step; it is called only for a set
that :data:`CheckParameters` passed, so it does not refuse.
"""


class ParameterError(ValueError):
    """A parameter value refused at start: its message names the parameter, the value and what is allowed."""

    def __init__(self, node_name: str, message: str) -> None:
        super().__init__(message)
        self.node_name = node_name


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "double"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (list, tuple)):
        return f"{_type_name(value[0]) if len(value) else 'empty'} array"
    return type(value).__name__


@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: name, default, description (with its unit), optional range [low, high].

    `read_only` parameters are fixed at start (files, interfaces, sizes); the
    description says why ("read-only: ..."). The others are live.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False

    @property
    def type_name(self) -> str:
        """bool, integer, double, string or '<element> array', from the default."""
        return _type_name(self.default)

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        desc.type = Parameter.Type.from_parameter_value(self.default).value
        if self.low is not None and self.high is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(from_value=float(self.low), to_value=float(self.high), step=0.0)]
        return desc

    def range_text(self) -> str:
        """`[low, high]`, `>= low`, `<= high` or '' (no range)."""
        if self.low is not None and self.high is not None:
            return f"[{self.low}, {self.high}]"
        if self.low is not None:
            return f">= {self.low}"
        if self.high is not None:
            return f"<= {self.high}"
        return ""

    def coerce(self, value: Any) -> Any:
        """`value` as this parameter's type (an integer where a double is expected is taken); ValueError if not."""
        d = self.default
        if isinstance(d, (list, tuple)) and value is None:
            return []  # an empty list in a parameter file arrives without a type
        if isinstance(d, float) and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if isinstance(d, (list, tuple)) and isinstance(value, (list, tuple)):
            if d and isinstance(d[0], float) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                return [float(v) for v in value]
            if d and isinstance(d[0], str) and all(isinstance(v, str) for v in value):
                return list(value)
            if d and isinstance(d[0], int) and not isinstance(d[0], bool) and all(
                    isinstance(v, int) and not isinstance(v, bool) for v in value):
                return list(value)
            raise ValueError(f"parameter {self.name} = {value!r} is not of type {self.type_name}")
        if isinstance(value, bool) != isinstance(d, bool) or not isinstance(value, type(d)):
            raise ValueError(f"parameter {self.name} = {value!r} is of type {_type_name(value)}; expected {self.type_name}")
        return value

    def check(self, value: Any) -> str | None:
        """None when `value` (of the right type) is acceptable, else the reason."""
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not numeric:
            return None
        if isinstance(self.default, float) and not math.isfinite(value):
            return f"parameter {self.name} = {value} is not finite"
        if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            return f"parameter {self.name} = {value} is out of range {self.range_text()}"
        return None


def _as_declared_type(param: Parameter, spec: ParameterSpec | None) -> Parameter:
    """`param` as `spec`'s double or double array when it holds integers (a set of ``2`` for a double is ``2.0``)."""
    if spec is None:
        return param
    if param.type_ == Parameter.Type.INTEGER and isinstance(spec.default, float):
        return Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
    if (param.type_ == Parameter.Type.INTEGER_ARRAY and isinstance(spec.default, (list, tuple)) and spec.default
            and isinstance(spec.default[0], float)):
        return Parameter(param.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in param.value])
    return param


def with_read_only_reason(specs: Sequence[ParameterSpec], reason: str) -> tuple[ParameterSpec, ...]:
    """`specs` with `(read-only: reason)` added to each read-only one whose description gives no reason yet."""
    return tuple(
        dataclasses.replace(s, description=f"{s.description} ({READ_ONLY} {reason})")
        if s.read_only and READ_ONLY not in s.description else s
        for s in specs
    )


def renamed_node_parameters(node: Node, default_name: str, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """The parameters the process's ``--params-file`` files give `node` under `default_name`, when a rename
    (``-r __node:=``) left them unmatched; {} when it was not renamed or a section names its new name.

    Logs, as an error, when no section of the files matches the node by
    either name, and as a warning the sections it takes; sets ``use_sim_time``
    from them (rclpy declared it before). Raises ParamsFileError
    (:mod:`atlantis_ros.param_files`) for a file that is not a parameter file.
    """
    files = params_files_in(sys.argv if argv is None else argv)
    actual = node.get_fully_qualified_name()
    default = f"{node.get_namespace().rstrip('/')}/{default_name}"
    if not files:
        return {}
    renamed = dropped_by_rename(files, default, actual)
    if len(renamed.unmatched) == len(files):
        node.get_logger().error(f"no section of the parameter files {', '.join(map(str, files))} matches {actual}: "
                                "none of their parameters is in force")
    if actual == default or not renamed.taken:
        return {}
    node.get_logger().warning(f"renamed from {default}: taking the parameters of {'; '.join(renamed.taken_from)} "
                              f"(key a section {actual} or /**/{node.get_name()} to give this node its own)")
    sim_time = renamed.taken.get(USE_SIM_TIME)
    if isinstance(sim_time, bool):
        node.set_parameters([Parameter(USE_SIM_TIME, value=sim_time)])
    return dict(renamed.taken)


def declare_parameters(node: Node, specs: Sequence[ParameterSpec], *, check: CheckParameters | None = None,
                       apply: ApplyParameters | None = None, default_name: str | None = None) -> dict[str, Any]:
    """Declare `specs` on `node`, check the values given at start, install the on-set check and the post-set apply.

    `default_name` is the node's name before any ``-r __node:=`` rename: a
    renamed node keeps the parameter file sections of that name
    (:func:`renamed_node_parameters`), as they would apply under it.

    Returns the values by name, a dict that a successful set updates in place
    (a node that reads it at each step is live without `apply`). `check`
    (:data:`CheckParameters`) runs on every set of live parameters after the
    type and range checks, in the on-set callback; `apply`
    (:data:`ApplyParameters`) in the post-set callback. Neither runs at start:
    the node builds from the returned values. Raises :class:`ParameterError`
    (one line: the parameter, the value, what is allowed) for a bad value
    given at start.
    """
    by_name = {spec.name: spec for spec in specs}
    values: dict[str, Any] = {}
    node_name = node.get_name()
    inherited = {} if default_name is None else renamed_node_parameters(node, default_name)
    for spec in specs:
        # Declared untyped and unranged first so that a bad override gets our message, not rclpy's traceback;
        # the real descriptor (type, range, read-only) is set once the value passed.
        loose = ParameterDescriptor(description=spec.description, dynamic_typing=True)
        try:
            given = node.declare_parameter(spec.name, inherited.get(spec.name, spec.default), loose).value
        except ParameterException as exc:
            raise ParameterError(node_name, f"parameter {spec.name}: {exc}") from exc
        try:
            value = spec.coerce(given)
        except ValueError as exc:
            raise ParameterError(node_name, str(exc)) from exc
        reason = spec.check(value)
        if reason:
            raise ParameterError(node_name, reason)
        try:
            descriptor = spec.descriptor()
            typed = Parameter(spec.name, Parameter.Type(descriptor.type), value)
            node.set_descriptor(spec.name, descriptor, typed.get_parameter_value())
        except ParameterException as exc:
            raise ParameterError(node_name, f"parameter {spec.name} = {value!r}: {exc}") from exc
        values[spec.name] = value

    def ours(params: list[Parameter]) -> dict[str, Any]:
        """The values of the parameters in `params` that are ours, coerced (ValueError: the reason)."""
        return {p.name: by_name[p.name].coerce(p.value) for p in params if p.name in by_name}

    def pre_set(params: list[Parameter]) -> list[Parameter]:
        """`params` with an integer given for a double (or integers for a double array) made that double, as at
        start: rclpy would refuse the set by the descriptor's type before the on-set check."""
        return [_as_declared_type(p, by_name.get(p.name)) for p in params]

    def on_set(params: list[Parameter]) -> SetParametersResult:
        try:
            changed = ours(params)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        for name, value in changed.items():
            reason = by_name[name].check(value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        if changed and check is not None:
            try:
                check({**values, **changed}, frozenset(changed))
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def post_set(params: list[Parameter]) -> None:
        changed = ours(params)  # the on-set callback coerced these already: no error here
        if not changed:
            return
        values.update(changed)
        if apply is not None:
            apply(values, frozenset(changed))

    node.add_pre_set_parameters_callback(pre_set)
    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)
    return values
