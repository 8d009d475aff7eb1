"""The base layer of the core: it imports nothing else of atlantis_gnc.

- :mod:`.errors`          the exceptions of the core (each subclasses the built-in a caller would catch)
- :mod:`.shapes`          array shape and finiteness checks
- :mod:`.files`           checked, versioned YAML files (size limits, matrices, numbers)
- :mod:`.contract`        the GNC period and the actuator's rudder-rate limit, shared by files and nodes
"""

from .contract import (
    ACTUATOR_RUDDER_RATE_LIMIT_RAD_S,
    ACTUATOR_RUDDER_STOP_RAD,
    GNC_PERIOD_S,
    GNC_PERIOD_TOLERANCE_S,
    is_gnc_period,
)
from .errors import (
    AtlantisGncError,
    BagCorruptError,
    BagError,
    DesignError,
    GeometryError,
    IdentificationError,
    InsufficientDataError,
    MessageDefinitionError,
    MissingTopicError,
    ModelFileError,
    NonFiniteError,
    OrderError,
    RankDeficientError,
    RateLimitError,
    SampleTimeError,
    ShapeError,
    SpeedFloorError,
    WeightsError,
)
from .files import (
    one_line,
    read_versioned_yaml,
    require_keys,
    require_matrix_size,
    require_number,
    write_versioned_yaml,
    yaml_safe,
)
from .shapes import FloatArray, as_matrix, as_vector

__all__ = [
    "AtlantisGncError",
    "BagCorruptError",
    "BagError",
    "DesignError",
    "GeometryError",
    "IdentificationError",
    "InsufficientDataError",
    "MessageDefinitionError",
    "MissingTopicError",
    "ModelFileError",
    "NonFiniteError",
    "OrderError",
    "RankDeficientError",
    "RateLimitError",
    "SampleTimeError",
    "ShapeError",
    "SpeedFloorError",
    "WeightsError",
    "FloatArray",
    "as_matrix",
    "as_vector",
    "one_line",
    "read_versioned_yaml",
    "require_keys",
    "require_matrix_size",
    "require_number",
    "write_versioned_yaml",
    "yaml_safe",
    "ACTUATOR_RUDDER_RATE_LIMIT_RAD_S",
    "ACTUATOR_RUDDER_STOP_RAD",
    "GNC_PERIOD_S",
    "GNC_PERIOD_TOLERANCE_S",
    "is_gnc_period",
]
