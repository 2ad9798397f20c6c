"""Multi-modal predicted trajectories T_i,j with probabilities P(T_i,j | A_i)."""

from typing import Annotated, Literal

from pydantic import Field, model_validator

from giveway.schemas.v1.common import (
    MAX_AGENTS,
    MAX_MODES,
    MAX_TRAJECTORY_POINTS,
    Identifier,
    Message,
    Probability,
    Seconds,
    TimedPoint,
)
from giveway.schemas.v1.objects import TrackedObject

ModeKind = Literal["forward", "left", "right", "stop", "constant_velocity"]


class Mode(Message):
    kind: ModeKind
    probability: Probability
    lane_ids: Annotated[list[Identifier], Field(max_length=64, description="lane sequence the mode follows")]
    trajectory: Annotated[
        list[TimedPoint],
        Field(min_length=1, max_length=MAX_TRAJECTORY_POINTS, description="(t [s], x [m], y [m], yaw [rad], v [m/s])"),
    ]


class PredictedObject(Message):
    object: TrackedObject
    lane_ids: Annotated[list[Identifier], Field(max_length=16, description="lanes the agent is associated to")]
    modes: Annotated[list[Mode], Field(min_length=1, max_length=MAX_MODES)]

    @model_validator(mode="after")
    def _probabilities_sum_to_one(self) -> "PredictedObject":
        total = sum(m.probability for m in self.modes)
        if abs(total - 1.0) > 1e-3:
            raise ValueError(f"mode probabilities sum to {total:.4f}, not 1")
        return self


class PredictedObjects(Message):
    stamp: Seconds
    source_stamp: Seconds = Field(description="stamp of the ObjectList this answers")
    source_seq: Annotated[int, Field(ge=0)] = Field(description="envelope seq of the ObjectList this answers")
    objects: Annotated[list[PredictedObject], Field(max_length=MAX_AGENTS)]
