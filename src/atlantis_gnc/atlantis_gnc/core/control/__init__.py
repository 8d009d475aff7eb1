"""The line controller: models, designs and the step the controller node runs.

- :mod:`.kinematic`       the kinematic line-following model (eq. 22, 26-28)
- :mod:`.lqr`             Bryson's rule, LQR, the Fig. 3-4 analyses (eq. 23-25, 29)
- :mod:`.disturbance`     disturbance states (rudder trim, cross-track drift) and their observer gain
- :mod:`.lqg`             the LQG step (eq. 30-31) in two estimator forms, and the controller file
- :mod:`.control_loop`    the controller's step by stamps (gaps, duplicates, holds, resets, turns)
- :mod:`.ilos`            integral line-of-sight guidance, the peer baseline
- :mod:`.replay`          a recorded field log through a controller
"""

from .control_loop import ControlDecision, ControlInput, ControlLoop, LoopSettings, LoopStatus
from .disturbance import Disturbance, DisturbanceSpec
from .ilos import IlosController, IlosDecision, IlosInput, IlosLoop, IlosParameters, ilos_parameters_from_settings
from .kinematic import discretize, kinematic_model, normalized_kinematic_model
from .lqg import (
    ControllerDesign,
    ControllerKind,
    EstimatorForm,
    LqgController,
    controller_system,
    design_controller,
    load_controller,
    measurement,
    save_controller,
)
from .replay import MODE_NAMES, RecordedCommand, ReplayResult, replay

__all__ = [
    "discretize",
    "kinematic_model",
    "normalized_kinematic_model",
    "Disturbance",
    "DisturbanceSpec",
    "ControllerDesign",
    "ControllerKind",
    "EstimatorForm",
    "LqgController",
    "controller_system",
    "design_controller",
    "load_controller",
    "measurement",
    "save_controller",
    "ControlDecision",
    "ControlInput",
    "ControlLoop",
    "LoopSettings",
    "LoopStatus",
    "IlosController",
    "IlosDecision",
    "IlosInput",
    "IlosLoop",
    "IlosParameters",
    "ilos_parameters_from_settings",
    "RecordedCommand",
    "ReplayResult",
    "MODE_NAMES",
    "replay",
]
