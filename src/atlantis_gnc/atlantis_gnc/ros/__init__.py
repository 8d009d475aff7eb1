"""ROS 2 glue shared by the nodes of every Atlantis package: the boat namespace, parameters, spinning, QoS, stamps.

Only this subpackage and the node modules import rclpy; the cores never do.
"""

from .names import BOAT_NAMESPACE, boat_topic, in_boat_namespace
from .params import ParameterError, ParameterSpec, declare_parameters
from .qos import COMMAND_QOS, GNC_OUTPUT_QOS, LATCHED_QOS, LOSSLESS_QOS, SENSOR_QOS, SENSOR_STREAM_QOS
from .spin import run_node, run_nodes
from .stamps import ns_to_stamp, stamp_to_ns

__all__ = [
    "BOAT_NAMESPACE",
    "boat_topic",
    "in_boat_namespace",
    "ParameterSpec",
    "ParameterError",
    "declare_parameters",
    "COMMAND_QOS",
    "GNC_OUTPUT_QOS",
    "LATCHED_QOS",
    "SENSOR_QOS",
    "SENSOR_STREAM_QOS",
    "LOSSLESS_QOS",
    "run_node",
    "run_nodes",
    "stamp_to_ns",
    "ns_to_stamp",
]
