"""Ego's own state and planned path (A_0 and T_0,0 in the paper)."""

from typing import Annotated

from pydantic import Field, model_validator

from giveway.schemas.v1.common import (
    MAX_ROUTE_WAYPOINTS,
    Dimensions,
    Finite,
    Identifier,
    Message,
    Pose,
    Seconds,
    Waypoint,
)


class EgoState(Message):
    stamp: Seconds
    pose: Pose
    speed: Annotated[float, Field(ge=-5.0, le=100.0, allow_inf_nan=False, description="[m/s]")]
    acceleration: Annotated[float, Field(ge=-30.0, le=30.0, allow_inf_nan=False, description="[m/s²]")] = 0.0
    dimensions: Dimensions


class EgoRoute(Message):
    stamp: Seconds
    waypoints: Annotated[list[Waypoint], Field(min_length=2, max_length=MAX_ROUTE_WAYPOINTS)]
    lane_ids: Annotated[list[Identifier], Field(min_length=2, max_length=MAX_ROUTE_WAYPOINTS)]
    arc_length: Annotated[
        list[Annotated[Finite, Field(ge=0.0)]],
        Field(min_length=2, max_length=MAX_ROUTE_WAYPOINTS, description="[m] along the route from its first waypoint"),
    ]

    @model_validator(mode="after")
    def _aligned(self) -> "EgoRoute":
        if not (len(self.waypoints) == len(self.lane_ids) == len(self.arc_length)):
            raise ValueError("waypoints, lane_ids and arc_length must have the same length")
        if any(b < a for a, b in zip(self.arc_length, self.arc_length[1:], strict=False)):
            raise ValueError("arc_length must be non-decreasing")
        return self
