"""Parameters of the map service (defaults in map.yaml next to this file)."""

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

DEFAULTS = Path(__file__).with_name("map.yaml")


class Routing(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    lane_changes: bool = Field(default=True, description="routes may change to a left/right neighbour lane")
    lane_change_cost: float = Field(
        default=10.0, ge=0.0, description="[m] cost of one lane change (lanelet2's RoutingCostDistance default)"
    )
    nearest_lane_max_distance: float = Field(
        default=3.0, gt=0.0, description="[m] a pose farther than this from every lane has no nearest lane"
    )
    nearest_lane_max_heading_difference: float = Field(
        default=0.785, gt=0.0, le=3.1416, description="[rad] a lane pointing further away is not the pose's lane"
    )


class MapParams(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    waypoint_spacing: float = Field(default=1.0, gt=0.0, le=1.0, description="[m] between resampled lane waypoints")
    default_lane_width: float = Field(default=3.5, gt=0.0, le=20.0, description="[m] where the map gives none")
    default_speed_limit: float = Field(default=13.89, gt=0.0, le=100.0, description="[m/s] where the map gives none")
    lanelet2_origin: tuple[float, float] | None = Field(
        default=None, description="[deg] (lat, lon) of the UTM projector origin; null = mean of the file's nodes"
    )
    max_origin_distance: float = Field(
        default=50_000.0, gt=0.0, description="[m] a Lanelet2 node farther than this from the origin is an error"
    )
    routing: Routing = Routing()
