"""QoS profiles chosen per kind of topic."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

__all__ = ["SENSOR_QOS", "SENSOR_STREAM_QOS", "COMMAND_QOS", "LOSSLESS_QOS", "LATCHED_QOS"]

SENSOR_QOS = qos_profile_sensor_data
"""Telemetry nobody steers by (wind, wing): best effort, keep last 5 (a late sample is worth less than a new one)."""

SENSOR_STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE)
"""The sensor samples a GNC step is built from (GPS, heading, rudder angle, hull speed): reliable with 2 s of
100 Hz history, so no sample the step matches by stamp is lost, on a busy machine either; a reliable
publisher still serves best-effort subscribers (sensor-data tools)."""

COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
"""Commands and the GNC chain: reliable, so no command or track error is silently lost (stale ones are refused
by their stamps); 20 s of 5 Hz history for the recorder and the scorer on a busy machine."""

LOSSLESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
"""What a simulation is scored by (true state, diagnostics): reliable, deep enough that a scorer that falls
behind for a while loses nothing."""

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Configuration (the mission): a late joiner gets the last one."""
