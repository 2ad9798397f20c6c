"""Request/reply bodies of the map service's queryables."""

from typing import Annotated

from pydantic import Field, model_validator

from giveway.schemas.v1.common import Finite, Identifier, Message, NonNegMeters, Pose


class RouteRequest(Message):
    """Either two lane ids or two poses (the nearest lanes are taken)."""

    from_lane: Identifier | None = None
    to_lane: Identifier | None = None
    from_pose: Pose | None = None
    to_pose: Pose | None = None

    @model_validator(mode="after")
    def _one_form(self) -> "RouteRequest":
        lanes = self.from_lane is not None and self.to_lane is not None
        poses = self.from_pose is not None and self.to_pose is not None
        if lanes == poses:
            raise ValueError("give either from_lane and to_lane, or from_pose and to_pose")
        return self


class NearestLaneRequest(Message):
    pose: Pose
    max_distance: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False, description="[m]")] = 3.0
    max_heading_difference: Annotated[float, Field(gt=0.0, le=3.1416, allow_inf_nan=False, description="[rad]")] = 0.785


class NearestLaneReply(Message):
    lane: Identifier | None = Field(description="None when no lane is within the limits")
    lateral_offset: Finite | None = Field(default=None, description="[m], left positive")
    arc_length: NonNegMeters | None = Field(default=None, description="[m] along the lane")
    heading_difference: Finite | None = Field(default=None, description="[rad]")
