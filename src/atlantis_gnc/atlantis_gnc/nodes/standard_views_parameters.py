"""The standard_views node's parameters: name, default, description with units, range, live or read-only.

One table (atlantis_ros.params.ParameterSpec), declared by
atlantis_gnc.nodes.standard_views; the sensor noise is read by
atlantis_gnc.core.views.geometry.ViewNoise.from_parameters;
`params/standard_views.yaml` gives the project's values.
"""

from __future__ import annotations

from atlantis_ros.params import ParameterSpec

__all__ = ["PARAMETERS"]

_LIVE = " (live)"
PARAMETERS = (
    ParameterSpec("lines", [0.0], "the mission as line_guidance gets it: lat_a, lon_a, lat_b, lon_b (deg) per line; "
                  "[0.0] for none (read-only: the map frame is fixed at start)", read_only=True),
    ParameterSpec("origin", [0.0], "map frame origin [lat_deg, lon_deg]; [0.0]: the first line's start, or with no "
                  "lines the first good fix (read-only: the map frame is fixed at start)", read_only=True),
    ParameterSpec("map_frame", "map", "frame of odom, path and markers (REP-105; read-only: frames are fixed at start)",
                  read_only=True),
    ParameterSpec("base_frame", "base_link", "the hull's frame, child of odom and frame of imu (read-only: frames are fixed at start)", read_only=True),
    ParameterSpec("heading_std_deg", 0.5, "heading sensor standard deviation, deg (its spec)" + _LIVE, 0.0, 90.0),
    ParameterSpec("yaw_rate_std_deg_s", 0.3, "yaw rate standard deviation, deg/s (its spec)" + _LIVE, 0.0, 90.0),
    ParameterSpec("roll_pitch_std_deg", 5.0, "roll and pitch are not measured and reported 0 with this standard "
                  "deviation, deg" + _LIVE, 0.0, 90.0),
    ParameterSpec("roll_pitch_rate_std_deg_s", 5.0, "roll and pitch rates, not measured, reported 0 with this standard "
                  "deviation, deg/s" + _LIVE, 0.0, 180.0),
    ParameterSpec("velocity_std_mps", 0.05, "GPS velocity standard deviation per axis, m/s (its spec)" + _LIVE, 0.0, 10.0),
    ParameterSpec("position_std_m", 0.36, "GPS position standard deviation, m, for fixes that carry no covariance"
                  + _LIVE, 0.0, 100.0),
    ParameterSpec("heading_max_age_s", 0.05, "a heading farther than this from a fix's stamp is not its heading, s"
                  + _LIVE, 0.001, 10.0),
    ParameterSpec("velocity_max_age_s", 0.15, "a GPS velocity farther than this from a fix's stamp is not its "
                  "velocity, s" + _LIVE, 0.001, 10.0),
    ParameterSpec("track_max_points", 2000, "points of the track marker at most, the oldest dropped (read-only: the track is sized at start)",
                  2, 1_000_000, read_only=True),
    ParameterSpec("track_min_spacing_m", 1.0, "a track point is kept this far from the last one kept, m (read-only: the track is set up at start)",
                  0.0, 1000.0, read_only=True),
    ParameterSpec("markers_period_s", 0.5, "markers are published once per this much fix time, s" + _LIVE, 0.0, 60.0),
    ParameterSpec("boat_length_m", 5.8, "length of the boat marker, m (a Prindle-19: 5.8 m)" + _LIVE, 0.1, 100.0),
)
