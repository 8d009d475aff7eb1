"""The line_guidance node's parameters: name, default, description with units, range, live or read-only.

One table (atlantis_ros.params.ParameterSpec), declared by
atlantis_gnc.nodes.line_guidance and read by
atlantis_gnc.core.navigation.guidance_step.GuidanceStep.from_parameters
(the live ones by GuidanceSettings.from_parameters); `params/line_guidance.yaml`
gives the project's values.
"""

from __future__ import annotations

from atlantis_gnc.core.navigation import MAX_LINE_LENGTH_M, MAX_LINES
from atlantis_ros.params import ParameterSpec

__all__ = ["PARAMETERS"]

_AT_START = "read-only: the sample synchronizer is built at start"
_DR_AT_START = "read-only: the dead reckoner is built at start"
_MISSION_AT_START = "read-only: the mission at start; send a new one with the set_mission service"
_LIVE = " (live)"

PARAMETERS = (
    ParameterSpec("gnc_period_s", 0.2, "GNC period, s (the paper: 5 Hz); a GPS fix at least this (less pace_tolerance_s) "
                  "after the last pacing fix paces a step: with a 10 Hz GPS every other fix "
                  "(read-only: the controller's model is sampled at it)", 0.01, 2.0, read_only=True),
    ParameterSpec("pace_tolerance_s", 0.05, f"tolerance of the pacing rule, s (half the GPS period) ({_AT_START})", 0.0, 1.0,
                  read_only=True),
    ParameterSpec("sample_tolerance_s", 0.005, f"a sample stamped within this after the fix counts as taken with it, s "
                  f"({_AT_START})", 0.0, 0.1, read_only=True),
    ParameterSpec("velocity_max_age_s", 0.15, f"a GPS velocity older than this at the fix makes the step invalid, s ({_AT_START})",
                  0.01, 10.0, read_only=True),
    ParameterSpec("rudder_max_age_s", 0.05, f"a rudder angle older than this at the fix makes the step invalid, s ({_AT_START})",
                  0.01, 10.0, read_only=True),
    ParameterSpec("heading_max_age_s", 0.05, f"a heading older than this at the fix makes the step invalid, s ({_AT_START})",
                  0.01, 10.0, read_only=True),
    ParameterSpec("frozen_after_s", 2.0, f"a rudder angle or heading unchanged for this long is frozen (invalid), s; 0: no "
                  f"check ({_AT_START})", 0.0, 60.0, read_only=True),
    ParameterSpec("sample_wait_timeout_s", 0.05, "longest wait for a fix's samples before the step goes with what it has, s "
                  "(wall; in lockstep simulation long, params/sim.yaml, so a busy machine cannot change a step)" + _LIVE,
                  0.001, 60.0),
    ParameterSpec("speed_floor_mps", 1.0, "lower bound of the normalizing speed, m/s (eq. 26-27)" + _LIVE, 0.1, 10.0),
    ParameterSpec("normalization", "exact", "speed normalization: exact (Y/V^2, psi/V), paper (Y/V, psi/V) or none "
                  "(live: the controller's model must use the same)"),
    ParameterSpec("min_course_speed_mps", 0.3, "below this speed the heading replaces the GPS course, m/s" + _LIVE, 0.0, 5.0),
    ParameterSpec("turn_capture_deg", 20.0, "a turn ends when the azimuth error to the next line is within this, deg" + _LIVE,
                  1.0, 90.0),
    ParameterSpec("lines", [0.0], f"mission at start: lat_a, lon_a, lat_b, lon_b (deg) per line; [0.0] for none "
                  f"({_MISSION_AT_START})", read_only=True),
    ParameterSpec("loop", False, f"start the mission at start again after its last line ({_MISSION_AT_START})", read_only=True),
    ParameterSpec("water_speed_max_age_s", 0.05, f"a water speed older than this at a dead-reckoned step makes it invalid, s "
                  f"({_AT_START})", 0.01, 10.0, read_only=True),
    ParameterSpec("fix_timeout_s", 0.08, "a step goes without a fix this long after the expected pacing fix, s (node clock); "
                  "below the GPS period (the fix after a lost one then does not pace: the 5 Hz phase is kept), and "
                  "gnc_period_s + this under 0.4 s (the bridge's and the controller's deadlines)"
                  + _LIVE, 0.01, 2.0),
    ParameterSpec("dead_reckoning_max_gap_s", 0.5, "a gap between heading or water speed samples longer than this ends "
                  f"dead reckoning until the next good fix, s ({_DR_AT_START})", 0.02, 10.0, read_only=True),
    ParameterSpec("max_speed_mps", 6.0, "outlier gate: the boat's top speed over ground (current included), m/s" + _LIVE,
                  0.1, 50.0),
    ParameterSpec("outlier_sigma_factor", 5.0, "outlier gate: sigmas of the fixes' and the navigation's error added "
                  "to the reachable distance" + _LIVE, 0.5, 100.0),
    ParameterSpec("navigation_sigma_m", 0.5, "outlier gate: navigation error between fixes not in their covariance, m" + _LIVE,
                  0.0, 100.0),
    ParameterSpec("default_fix_sigma_m", 2.5, "outlier gate: horizontal sigma of a fix without a covariance, m" + _LIVE,
                  0.01, 100.0),
    ParameterSpec("outlier_reaccept_count", 5, "outlier gate: this many consecutive refused fixes consistent with "
                  "one another are a real jump and accepted" + _LIVE, 1, 1000),
    ParameterSpec("max_lines", MAX_LINES, "SetMission: most lines in a mission (read-only: a limit of the service, "
                  "fixed at start)", 1, 100000, read_only=True),
    ParameterSpec("max_line_length_m", MAX_LINE_LENGTH_M, "SetMission: longest line (and gap between lines), m: the "
                  "tangent plane's along-track error stays under 5 mm to 10 km (atlantis_gnc.core.navigation.mission) "
                  "(read-only: a limit of the service, fixed at start)", 1.0, 20000.0, read_only=True),
)
