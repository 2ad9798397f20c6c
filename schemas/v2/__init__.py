"""Version 2 of the streams whose wire form changed in a breaking way: prediction/objects
(packed trajectories). Every other stream is still at v1; a v2 model reuses the v1 models
of the parts that did not change (``TrackedObject``)."""

from giveway.schemas.v2.prediction import (
    POINT_BYTES,
    POINT_FIELDS,
    MapRef,
    Mode,
    ModeKind,
    PredictedObject,
    PredictedObjects,
    Trajectory,
)

__all__ = [
    "POINT_BYTES",
    "POINT_FIELDS",
    "MapRef",
    "Mode",
    "ModeKind",
    "PredictedObject",
    "PredictedObjects",
    "Trajectory",
]
