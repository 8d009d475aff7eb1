"""QoS profiles chosen per kind of topic."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

__all__ = ["SENSOR_QOS", "COMMAND_QOS", "LATCHED_QOS"]

SENSOR_QOS = qos_profile_sensor_data
"""High-rate telemetry: best effort, keep last 5 (a late sample is worth less than a new one)."""

COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
"""Commands and the GNC chain: reliable, so no command or track error is silently lost."""

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Configuration (the mission): a late joiner gets the last one."""
