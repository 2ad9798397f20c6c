"""Field types shared by the v1 models: finite numbers with units, bounded arrays."""

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

# Every float on the wire must be finite: NaN/inf never reach a decision.
Finite = Annotated[float, Field(allow_inf_nan=False)]
Meters = Annotated[float, Field(allow_inf_nan=False, description="[m]")]
NonNegMeters = Annotated[float, Field(ge=0.0, allow_inf_nan=False, description="[m]")]
Radians = Annotated[float, Field(allow_inf_nan=False, description="[rad]")]
Seconds = Annotated[float, Field(ge=0.0, allow_inf_nan=False, description="[s] since the epoch or sim start")]
Speed = Annotated[float, Field(allow_inf_nan=False, description="[m/s]")]
Probability = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
Identifier = Annotated[str, Field(min_length=1, max_length=128)]

# (x [m], y [m], yaw [rad]) in the map frame.
Waypoint = tuple[Meters, Meters, Radians]
# (t [s] from the prediction stamp, x [m], y [m], yaw [rad], v [m/s]).
TimedPoint = tuple[
    Annotated[float, Field(ge=0.0, allow_inf_nan=False)], Meters, Meters, Radians, Speed
]

MAX_LANES = 20_000
MAX_WAYPOINTS_PER_LANE = 5_000
MAX_STOP_LINES = 5_000
MAX_ROUTE_WAYPOINTS = 20_000
# The validation context a reader decodes with (giveway.schemas.envelope): models whose items
# are many check them together, in one pass over all items, instead of item by item; where
# that finds a problem the reader validates again without it, item by item, which raises
# the problem where it is. Building a model in Python checks item by item as always.
BULK_CHECKS = "giveway.bulk"
DECODE_CONTEXT = {BULK_CHECKS: True}

MAX_AGENTS = 1_000
MAX_MODES = 16
MAX_TRAJECTORY_POINTS = 200


class Message(BaseModel):
    """Base of every wire model: immutable and strict about unknown fields."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class Pose(Message):
    x: Meters
    y: Meters
    yaw: Radians


class Dimensions(Message):
    length: Annotated[float, Field(gt=0.0, le=30.0, allow_inf_nan=False, description="[m]")]
    width: Annotated[float, Field(gt=0.0, le=5.0, allow_inf_nan=False, description="[m]")]
    height: Annotated[float, Field(gt=0.0, le=6.0, allow_inf_nan=False, description="[m]")] = 1.5
