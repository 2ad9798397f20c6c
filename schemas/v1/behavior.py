"""Behaviour state of ego (paper Figure 2 plus YieldStop / YieldWait)."""

from typing import Annotated, Literal

from pydantic import Field

from giveway.schemas.v1.common import Message, Seconds

StateName = Literal[
    "Forward",
    "Follow",
    "StopLineStop",
    "StopLineWait",
    "YieldStop",
    "YieldWait",
    "TrafficLightStop",
    "TrafficLightWait",
    "EmergencyStop",
]


class BehaviorState(Message):
    stamp: Seconds
    state: StateName
    target_speed: Annotated[float, Field(ge=0.0, le=100.0, allow_inf_nan=False, description="[m/s]")]
    stop_distance: Annotated[float, Field(allow_inf_nan=False, description="[m] to the stop point")] | None = None
    deceleration: Annotated[float, Field(ge=0.0, le=30.0, allow_inf_nan=False, description="[m/s²] commanded")] = 0.0
    since: Seconds = Field(description="when the current state was entered")
    reason: Annotated[str, Field(max_length=500)]
    source_stamp: Seconds | None = Field(default=None, description="ObjectList stamp behind the decision used")
    source_seq: Annotated[int, Field(ge=0)] | None = None
