"""What a standard ROS or Foxglove tool shows of the boat.

- :mod:`.views`           standard messages (Imu, Odometry, Path) from the boat's samples
- :mod:`.geometry`        what each standard view shows: IMU numbers, map origin, path poses, markers
- :mod:`.live_view`       the Foxglove channels and the layout of the live view
- :mod:`.ros2msg`         a ROS type's ros2msg schema (its .msg text and its dependencies'), as foxglove_bridge sends it
- :mod:`.ws_subprotocol`  the Foxglove server front's handshake: foxglove.websocket.v1 clients on foxglove-sdk
"""

from .geometry import (
    ImuView,
    MapPose,
    MarkerKind,
    MarkerView,
    Rgba,
    ViewNoise,
    fix_covariance,
    imu_view,
    map_frame_at_start,
    marker_views,
    markers_due,
    path_poses,
)
from .views import (
    FixMatcher,
    MapFrame,
    MatchedFix,
    OdometryView,
    Quaternion,
    StampedSamples,
    TrackHistory,
    imu_covariances,
    line_path,
    mission_lines,
    odometry_view,
    yaw_quaternion,
)

__all__ = [
    "FixMatcher",
    "MapFrame",
    "MatchedFix",
    "OdometryView",
    "Quaternion",
    "StampedSamples",
    "TrackHistory",
    "imu_covariances",
    "line_path",
    "mission_lines",
    "odometry_view",
    "yaw_quaternion",
    "ImuView",
    "MarkerKind",
    "MarkerView",
    "MapPose",
    "Rgba",
    "ViewNoise",
    "fix_covariance",
    "imu_view",
    "map_frame_at_start",
    "marker_views",
    "markers_due",
    "path_poses",
]
