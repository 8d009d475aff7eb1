"""Where the boat is and where the line is: geometry, the track error, and the samples of a step.

- :mod:`.geodesy`         the local tangent plane (ENU) of a mission
- :mod:`.guidance`        lines, the mission, the track error (cross-track Y, azimuth error psi, along-track)
- :mod:`.mission`         SetMission's checks (limits of the tangent plane, counts) and its answer
- :mod:`.dead_reckoning`  cross-track through a lost fix (heading and water speed integrated)
- :mod:`.fix_gate`        the outlier gate on the GPS fixes
- :mod:`.pacing`          the fix that paces a GNC step
- :mod:`.sample_sync`     the samples that belong to a step's stamp
- :mod:`.turns`           open-loop feed-forward turns between lines
- :mod:`.guidance_step`   one GNC step of the line guidance: fixes and samples in, track errors out
"""

from .dead_reckoning import DeadReckoner, DeadReckoningError
from .fix_gate import FixGate, GateDecision, horizontal_sigma_m
from .geodesy import LocalTangentPlane
from .guidance import (
    GeoLine,
    Mission,
    Phase,
    TrackError,
    course_over_ground,
    invalid_track_error,
    track_error,
    wrap_angle,
)
from .guidance_step import FixOutcome, GuidanceOutput, GuidanceSettings, GuidanceStep, PositionSource
from .mission import (
    MAX_LINE_LENGTH_M,
    MAX_LINES,
    MissionError,
    MissionReply,
    RequestedLine,
    check_mission,
    requested_lines,
)
from .pacing import FixPacer
from .sample_sync import FixSynchronizer, SensorBuffer, StepInputs
from .turns import turn_rate_command

__all__ = [
    "LocalTangentPlane",
    "GeoLine",
    "Mission",
    "Phase",
    "TrackError",
    "course_over_ground",
    "invalid_track_error",
    "track_error",
    "wrap_angle",
    "MissionError",
    "MAX_LINES",
    "MAX_LINE_LENGTH_M",
    "check_mission",
    "RequestedLine",
    "requested_lines",
    "MissionReply",
    "DeadReckoner",
    "DeadReckoningError",
    "FixGate",
    "GateDecision",
    "horizontal_sigma_m",
    "FixPacer",
    "FixSynchronizer",
    "SensorBuffer",
    "StepInputs",
    "turn_rate_command",
    "GuidanceStep",
    "GuidanceSettings",
    "GuidanceOutput",
    "FixOutcome",
    "PositionSource",
]
