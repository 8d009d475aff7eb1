"""The pure numerical core of atlantis_gnc: numpy, scipy and python-control only, no rclpy.

Modules, one concept each:

- :mod:`.statespace`    StateSpaceModel and the model file
- :mod:`.kinematic`     the kinematic line-following model (eq. 22, 26-28)
- :mod:`.normalization` speed normalization of the outputs (eq. 26-28)
- :mod:`.lqr`           Bryson's rule, LQR, Fig. 3-4 analyses (eq. 23-25, 29)
- :mod:`.okid`          observer Markov parameters (eq. 12-21)
- :mod:`.era`           ERA and ERA/DC realization, Hankel singular values
- :mod:`.identification` OKID -> ERA/DC -> A, B, C, D, G
- :mod:`.order_selection` the model order chosen on held-out passes
- :mod:`.model_checks`  signs, pole kinds, closed-loop data
- :mod:`.validation`    reconstruction of held-out passes (Fig. 8-9)
- :mod:`.lqg`           the LQG step (eq. 30-31) in two estimator forms, and the controller file
- :mod:`.disturbance`   disturbance states (rudder trim, cross-track drift) and their observer gain
- :mod:`.margins`       gain, phase and delay margins of the loop (python-control)
- :mod:`.ilos`          integral line-of-sight guidance, the peer baseline
- :mod:`.pacing`, :mod:`.sample_sync` the fix that paces a GNC step, the samples that belong to it
- :mod:`.control_loop`  the controller's step by stamps (gaps, duplicates, holds, resets, turns)
- :mod:`.geodesy`, :mod:`.guidance` line geometry and the mission
- :mod:`.mission`       SetMission's checks (limits of the tangent plane, counts)
- :mod:`.dead_reckoning`, :mod:`.fix_gate` cross-track through a lost fix, the outlier gate
- :mod:`.failsafe`, :mod:`.heading_hold`, :mod:`.innovation_gate` the controller's staged failsafes
- :mod:`.contract`      the GNC period and the actuator's rate limit, shared by files and nodes
- :mod:`.files`, :mod:`.bags` checked YAML files, bags read with clean errors
- :mod:`.bag_writer`, :mod:`.recording` crash-safe, split rosbag2 bags with their QoS, the clock gate
- :mod:`.replay`        a recorded field log through a controller
- :mod:`.views`, :mod:`.live_view` standard messages (Imu, Odometry, Path) and the Foxglove channels
"""

from .errors import (
    AtlantisGncError,
    DesignError,
    GeometryError,
    IdentificationError,
    InsufficientDataError,
    ModelFileError,
    NonFiniteError,
    OrderError,
    RankDeficientError,
    ShapeError,
)
from .normalization import Normalization, SpeedNormalization
from .statespace import StateSpaceModel, load_model, save_model

__all__ = [
    "AtlantisGncError",
    "DesignError",
    "GeometryError",
    "IdentificationError",
    "InsufficientDataError",
    "ModelFileError",
    "NonFiniteError",
    "OrderError",
    "RankDeficientError",
    "ShapeError",
    "Normalization",
    "SpeedNormalization",
    "StateSpaceModel",
    "load_model",
    "save_model",
]
