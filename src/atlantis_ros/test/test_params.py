"""atlantis_ros.params on a real node: one type rule at start and on set, through the parameter services.

`ros2 param set` is rclpy's parameter service; AsyncParameterClient is what
it calls, so these are the command line's answers.
"""

from __future__ import annotations

from typing import Any

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from atlantis_ros.params import ParameterError, ParameterSpec, declare_parameters
from harness.pytest_plugin import spin_until

SPECS = (
    ParameterSpec("gain", 1.0, "a live double", 0.0, 10.0),
    ParameterSpec("weights", [1.0, 2.0], "a live double array"),
    ParameterSpec("count", 3, "a live integer", 0, 10),
    ParameterSpec("name", "a", "a live string"),
)


class Client:
    def __init__(self, context: Any, executor: Any, target: Node) -> None:
        self.node = Node("param_client", context=context)
        executor.add_node(self.node)
        self.executor = executor
        self.client = AsyncParameterClient(self.node, target.get_fully_qualified_name())
        spin_until(executor, self.client.services_are_ready, 20.0, what="the parameter services")

    def _result(self, future: Any) -> Any:
        spin_until(self.executor, future.done, 20.0, what="a parameter service answer")
        return future.result()

    def set(self, name: str, value: Any) -> Any:
        return self._result(self.client.set_parameters([Parameter(name, value=value)])).results[0]

    def get(self, name: str) -> Any:
        msg = self._result(self.client.get_parameters([name])).values[0]
        return Parameter.from_parameter_msg(_as_msg(name, msg)).value


def _as_msg(name: str, value: Any) -> Any:
    from rcl_interfaces.msg import Parameter as ParameterMsg

    return ParameterMsg(name=name, value=value)


def _node(context: Any, overrides: list[Parameter] | None = None) -> tuple[Node, dict[str, Any]]:
    node = Node("params_under_test", context=context, parameter_overrides=overrides or [])
    return node, declare_parameters(node, SPECS)


def test_an_integer_for_a_double_is_taken_at_start_and_on_set_alike(ros_context, executor):
    node, values = _node(ros_context, [Parameter("gain", value=2), Parameter("weights", value=[3, 4])])
    executor.add_node(node)
    assert values["gain"] == 2.0 and isinstance(values["gain"], float)
    assert values["weights"] == [3.0, 4.0] and all(isinstance(v, float) for v in values["weights"])
    client = Client(ros_context, executor, node)
    result = client.set("gain", 5)
    assert result.successful, result.reason
    assert client.get("gain") == 5.0 and isinstance(client.get("gain"), float)
    assert values["gain"] == 5.0 and isinstance(values["gain"], float)
    result = client.set("weights", [7, 8, 9])
    assert result.successful, result.reason
    assert list(client.get("weights")) == [7.0, 8.0, 9.0] and values["weights"] == [7.0, 8.0, 9.0]


def test_the_type_rule_still_refuses_what_it_refuses_at_start(ros_context, executor):
    with pytest.raises(ParameterError, match="gain"):
        _node(ros_context, [Parameter("gain", value="fast")])
    node, values = _node(ros_context)
    executor.add_node(node)
    client = Client(ros_context, executor, node)
    assert not client.set("gain", "fast").successful
    assert not client.set("count", 2.5).successful  # a double for an integer is not rounded
    assert not client.set("gain", 50).successful  # an integer converted is still range-checked
    assert client.get("gain") == 1.0 and values["gain"] == 1.0 and values["count"] == 3
