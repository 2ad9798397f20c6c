"""Perceived agents A_1..A_I (paper section 3: x, y, z, yaw, v, w, h).

Minor version 1 adds ``turn_signal``: the direction indicator as perception reads it,
None where it was not read (older producers, occluded lamps)."""

from typing import Annotated, Literal

from pydantic import Field

from giveway.schemas.v1.common import MAX_AGENTS, Message, Meters, Radians, Seconds

ObjectClass = Literal["car", "truck", "bus", "motorcycle", "bicycle", "pedestrian", "unknown"]
# "hazard": both indicators flashing, which says nothing about a turn.
TurnSignal = Literal["off", "left", "right", "hazard"]


class TrackedObject(Message):
    track_id: Annotated[int, Field(ge=0, lt=2**31)]
    x: Meters
    y: Meters
    z: Meters = 0.0
    yaw: Radians
    v: Annotated[float, Field(ge=-5.0, le=100.0, allow_inf_nan=False, description="[m/s]")]
    width: Annotated[float, Field(gt=0.0, le=5.0, allow_inf_nan=False, description="[m]")]
    length: Annotated[float, Field(gt=0.0, le=30.0, allow_inf_nan=False, description="[m]")]
    height: Annotated[float, Field(gt=0.0, le=6.0, allow_inf_nan=False, description="[m]")] = 1.5
    object_class: ObjectClass = "car"
    turn_signal: TurnSignal | None = None  # since v1.1


class ObjectList(Message):
    stamp: Seconds
    objects: Annotated[list[TrackedObject], Field(max_length=MAX_AGENTS)]
