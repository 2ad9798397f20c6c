"""Version 3 of the streams whose wire form changed in a breaking way: prediction/objects
(the whole message in columns). The other streams stay at v1 (and prediction/objects v2
stays registered for its consumers); a v3 model reuses the parts that did not change."""

from giveway.schemas.v3.prediction import (
    MAX_AGENT_LANES,
    MAX_MODE_LANES,
    STATE_FIELDS,
    PredictedAgent,
    PredictedMode,
    PredictedObjects,
    TrackedState,
    column_problem,
    from_v2,
)

__all__ = [
    "MAX_AGENT_LANES",
    "MAX_MODE_LANES",
    "STATE_FIELDS",
    "PredictedAgent",
    "PredictedMode",
    "PredictedObjects",
    "TrackedState",
    "column_problem",
    "from_v2",
]
