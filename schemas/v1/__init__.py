"""Version 1 of every stream. Minor versions only add optional fields."""

from giveway.schemas.v1.behavior import BehaviorState, StateName
from giveway.schemas.v1.common import Dimensions, Pose
from giveway.schemas.v1.decision import (
    AgentVerdict,
    Clear,
    Committed,
    DecisionVariant,
    FailSafe,
    GivingWay,
    Leader,
    NoYieldArea,
    Verdict,
    Yield,
    YieldDecision,
)
from giveway.schemas.v1.diagnostics import Diagnostics, Rejection
from giveway.schemas.v1.ego import EgoRoute, EgoState
from giveway.schemas.v1.map import Lane, MapLanes, StopLine, StopLineKind, StopLines, same_map
from giveway.schemas.v1.objects import ObjectClass, ObjectList, TrackedObject, TurnSignal
from giveway.schemas.v1.prediction import Mode, ModeKind, PredictedObject, PredictedObjects
from giveway.schemas.v1.queries import NearestLaneReply, NearestLaneRequest, RouteRequest

__all__ = [
    "AgentVerdict",
    "BehaviorState",
    "Clear",
    "Committed",
    "DecisionVariant",
    "Diagnostics",
    "Dimensions",
    "EgoRoute",
    "EgoState",
    "FailSafe",
    "GivingWay",
    "Lane",
    "Leader",
    "MapLanes",
    "Mode",
    "ModeKind",
    "NearestLaneReply",
    "NearestLaneRequest",
    "NoYieldArea",
    "ObjectClass",
    "ObjectList",
    "Pose",
    "PredictedObject",
    "PredictedObjects",
    "Rejection",
    "RouteRequest",
    "StateName",
    "StopLine",
    "StopLineKind",
    "StopLines",
    "TrackedObject",
    "TurnSignal",
    "Verdict",
    "Yield",
    "YieldDecision",
    "same_map",
]
