"""can_bridge's parameters, declared in one place: name, default, description (units, why read-only), range.

The live ones (centring, `send_timeout_s`, `gps_position_std_m`) are checked
and applied by the node's parameter callbacks; the rest are read at start.
"""

from __future__ import annotations

from atlantis_ros.params import ParameterSpec

__all__ = ["PARAMETERS"]

_LIVE = " (live)"
_BUS = "read-only: the bus is opened at start"
_TIMERS = "read-only: its timer is created at start"
_LINK = "read-only: the bus link's back-off is set up at start"

PARAMETERS = (
    ParameterSpec("interface", "socketcan", f"python-can interface: socketcan on the boat, virtual or udp_multicast in tests "
                  f"({_BUS})", read_only=True),
    ParameterSpec("channel", "can0", f"python-can channel (can0, vcan0, a virtual channel name, a multicast group) ({_BUS})",
                  read_only=True),
    ParameterSpec("bitrate", 1_000_000, f"CAN bitrate, bit/s (interfaces that set it; socketcan's is set with ip link) ({_BUS})",
                  10_000, 1_000_000, read_only=True),
    ParameterSpec("dbc_file", "", "CAN database; empty for the one shipped in atlantis_can_bridge/data "
                  "(read-only: the database is loaded at start)", read_only=True),
    ParameterSpec("command_timeout_s", 0.3, "deadline after the last valid rudder command: then the bridge sends MODE_SAFE "
                  f"(centring) on its own, s ({_TIMERS})", 0.05, 10.0, read_only=True),
    ParameterSpec("command_max_age_s", 1.0, "a rudder or wing command whose stamp is older is refused, s "
                  "(read-only: the command gates are built at start)", 0.05, 10.0, read_only=True),
    ParameterSpec("centre_time_constant_s", 1.0, "centring law tau: rate = -angle / tau (bounded), s; at least the "
                  "command cycle (0.2 s) so it never overshoots centre" + _LIVE, 0.2, 10.0),
    ParameterSpec("centre_rate_max_rad_s", 0.1745, "bound on the centring rate, rad/s (0.1745 = 10 deg/s)" + _LIVE,
                  0.001, 0.4364),
    ParameterSpec("centre_deadband_rad", 0.0175, "no centring within this angle of centre, rad (0.0175 = 1 deg: 5 sigma of "
                  "the sensor noise)" + _LIVE, 0.0, 0.1),
    ParameterSpec("centre_angle_max_age_s", 0.1, "a measured rudder angle older than this is not used: centring rate 0, s"
                  + _LIVE, 0.01, 5.0),
    ParameterSpec("command_loss_feather_s", 5.0, f"after this long without a valid rudder command the wing is feathered, s "
                  f"({_TIMERS})", 0.1, 600.0, read_only=True),
    ParameterSpec("diagnostics_period_s", 1.0, f"period of /diagnostics, s ({_TIMERS})", 0.1, 10.0, read_only=True),
    ParameterSpec("reconnect_initial_s", 0.1, f"first delay before reopening a lost bus, s (doubles per back-off step) "
                  f"({_LINK})", 0.01, 10.0, read_only=True),
    ParameterSpec("reconnect_max_s", 5.0, f"longest delay between attempts to reopen the bus, s ({_LINK})", 0.1, 60.0,
                  read_only=True),
    ParameterSpec("healthy_reset_s", 10.0, "the back-off returns to its first step only after the bus has been this long "
                  f"without an error, s ({_LINK})", 0.1, 3600.0, read_only=True),
    ParameterSpec("errors_to_reopen", 3, "consecutive receive failures (or interface-down send failures) that make the "
                  f"bridge reopen the bus ({_LINK})", 1, 1000, read_only=True),
    ParameterSpec("bus_off_reopen_s", 1.0, "a bus-off (error frame) not cleared for this long makes the bridge reopen the "
                  f"bus, s ({_LINK})", 0.01, 60.0, read_only=True),
    ParameterSpec("receive_timeout_s", 0.05, "bound on one wait for a frame (how fast the thread sees shutdown), s "
                  "(read-only: the receive thread takes it at start)", 0.001, 1.0, read_only=True),
    ParameterSpec("send_timeout_s", 0.01, "bound on one send (a full transmit queue fails after it), s" + _LIVE, 0.0, 1.0),
    ParameterSpec("receive_buffer_bytes", 4_194_304, "kernel receive buffer asked for on the bus socket, bytes: bursts "
                  f"wait there instead of being dropped ({_BUS})", 65_536, 268_435_456, read_only=True),
    ParameterSpec("stamp_source", "auto", "frame stamps: receive_time, bus_time (the last BusTime frame) or auto "
                  "(bus_time on sim time, else receive_time) (read-only: the stamping is chosen at start)", read_only=True),
    ParameterSpec("gps_position_std_m", 0.36, "GPS position standard deviation reported in NavSatFix covariance, m" + _LIVE,
                  0.0, 100.0),
)
