"""What can_bridge publishes, as messages: the sensor topics' table and the conversions from the cores' records.

A :class:`SensorTopic` names a DBC message's topic, message type, frame id,
{message field: DBC signal} and whether a GNC step is built from it
(reliable, `SENSOR_STREAM_QOS`) or not (best effort, `SENSOR_QOS`). GPS has
its own conversions (the fix waits for its epoch's status: `core.gps_fix`):
:func:`fix_message`, :func:`velocity_message`. A diagnostics record
(`core.diagnostics.StatusReport`) becomes a DiagnosticStatus by
:func:`status_message`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import NavSatFix, NavSatStatus

from atlantis_can_bridge.core.dbc import DecodedFrame
from atlantis_can_bridge.core.diagnostics import StatusReport
from atlantis_can_bridge.core.gps_fix import GpsFix
from atlantis_msgs.msg import ApparentWind, Heading, RudderAngle, WaterSpeed, WingTail
from atlantis_ros.sensor_cdr import StampedFloats
from atlantis_ros.stamps import ns_to_stamp

__all__ = ["GPS_FIX_STATUS", "SensorTopic", "SENSOR_TOPICS", "sensor_writer", "fix_message", "velocity_message", "status_message"]

GPS_FIX_STATUS = {0: NavSatStatus.STATUS_NO_FIX, 1: NavSatStatus.STATUS_FIX, 2: NavSatStatus.STATUS_GBAS_FIX,
                  3: NavSatStatus.STATUS_GBAS_FIX}
"""DBC GPS_Velocity.fix_status -> NavSatStatus.status."""


@dataclass(frozen=True)
class SensorTopic:
    """A DBC message published as one message type: its topic, frame id, {field: signal} and QoS."""

    topic: str
    msg_type: Any
    frame_id: str
    fields: dict[str, str]
    steered_by: bool = True  # a GNC step uses it: reliable (SENSOR_STREAM_QOS), else best effort (SENSOR_QOS)


SENSOR_TOPICS = {
    "Heading": SensorTopic("heading", Heading, "base_link", {"yaw_rad": "yaw_rad", "yaw_rate_rad_s": "yaw_rate_rad_s"}),
    "RudderAngle": SensorTopic("rudder/angle", RudderAngle, "rudder", {"angle_rad": "angle_rad"}),
    "HullSpeed": SensorTopic("water_speed", WaterSpeed, "base_link", {"speed_mps": "speed_mps"}),
    "ApparentWind": SensorTopic("wind/apparent", ApparentWind, "masthead",
                                {"speed_mps": "speed_mps", "angle_rad": "angle_rad"}, steered_by=False),
    "WingTail": SensorTopic("wing/tail", WingTail, "wing", {"tail_angle_rad": "tail_angle_rad"}, steered_by=False),
}
"""The sensor frames that map one to one onto our messages (GPS has its own handlers)."""


def sensor_writer(spec: SensorTopic) -> Callable[[DecodedFrame, int], bytes]:
    """(frame, stamp ns) -> the serialized message of `spec`: a header and float64 fields, written as the bytes
    rclpy would serialize without building the message (atlantis_ros.sensor_cdr; most of a publish's cost at 100 Hz)."""
    cdr = StampedFloats(spec.msg_type, tuple(spec.fields))
    signals = tuple(spec.fields.values())

    def write(frame: DecodedFrame, stamp_ns: int) -> bytes:
        return cdr.write(stamp_ns, spec.frame_id, [frame.signals[s] for s in signals])

    return write


def fix_message(gps: GpsFix, *, position_std_m: float) -> NavSatFix:
    """A fix, its status mapped by :data:`GPS_FIX_STATUS` (none: no fix), its covariance from `position_std_m` (m)."""
    fix = NavSatFix()
    fix.header.stamp, fix.header.frame_id = ns_to_stamp(gps.stamp_ns), "gps"
    status = NavSatStatus.STATUS_NO_FIX if gps.fix_status is None else \
        GPS_FIX_STATUS.get(gps.fix_status, NavSatStatus.STATUS_NO_FIX)
    fix.status.status, fix.status.service = status, NavSatStatus.SERVICE_GPS
    fix.latitude, fix.longitude = gps.latitude_deg, gps.longitude_deg
    fix.altitude = math.nan
    var = position_std_m ** 2
    fix.position_covariance = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 4 * var]
    fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_APPROXIMATED
    return fix


def velocity_message(frame: DecodedFrame, stamp_ns: int) -> TwistStamped:
    """A GPS_Velocity frame as the ENU velocity (x east, y north, m/s)."""
    msg = TwistStamped()
    msg.header.stamp, msg.header.frame_id = ns_to_stamp(stamp_ns), "enu"
    msg.twist.linear.x, msg.twist.linear.y = frame.signals["velocity_east_mps"], frame.signals["velocity_north_mps"]
    return msg


def status_message(report: StatusReport) -> DiagnosticStatus:
    """A diagnostics record as a DiagnosticStatus, its values as strings in their order."""
    status = DiagnosticStatus(name=report.name, level=bytes([int(report.level)]), message=report.message,
                              hardware_id=report.hardware_id)
    status.values = [KeyValue(key=k, value=str(v)) for k, v in report.values]
    return status
