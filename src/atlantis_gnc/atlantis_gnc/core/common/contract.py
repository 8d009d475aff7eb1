"""The numbers the GNC computer shares with the boat's other modules: its period and the rudder actuator's limit.

One place for them, imported by the model and controller files, the tools
and the nodes, so that a file, a parameter and the loop cannot disagree.
The rudder-rate limit is the CAN database's (the bridge's package owns the
DBC and depends on this package, so the number is kept here and a test reads
the DBC through cantools and checks that the two agree).
"""

from __future__ import annotations

import math

__all__ = ["GNC_PERIOD_S", "GNC_PERIOD_TOLERANCE_S", "ACTUATOR_RUDDER_RATE_LIMIT_RAD_S", "ACTUATOR_RUDDER_STOP_RAD",
           "is_gnc_period"]

GNC_PERIOD_S = 0.2
"""Period of the GNC computer, s (the paper's 5 Hz): the sample time of every model and controller file."""
GNC_PERIOD_TOLERANCE_S = 1e-6
"""How far a file's sample time may be from GNC_PERIOD_S, s: a decimal written and read back, not another rate."""
ACTUATOR_RUDDER_RATE_LIMIT_RAD_S = 0.4364
"""Largest rudder rate the actuator accepts, rad/s: the range of signal rudder_rate_rad_s of message 512
(RudderCommand) in src/atlantis_can_bridge/atlantis_can_bridge/data/atlantis.dbc ([-0.4364|0.4364]), 25 deg/s."""
ACTUATOR_RUDDER_STOP_RAD = math.radians(25.0)
"""The rudder's mechanical stops, rad (+-25 deg on the Atlantis and the simulated boat): a rate command that would
drive the measured angle past a stop moves the rudder only up to it."""


def is_gnc_period(dt_s: float, *, period_s: float = GNC_PERIOD_S) -> bool:
    """Whether `dt_s` (s) is the GNC period within GNC_PERIOD_TOLERANCE_S."""
    return isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and abs(dt_s - period_s) <= GNC_PERIOD_TOLERANCE_S
