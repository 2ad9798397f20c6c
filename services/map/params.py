"""Parameters of the map service (defaults in map.yaml next to this file)."""

from pathlib import Path
from typing import ClassVar

from pydantic import Field

from giveway.runtime.params import YamlParams

DEFAULT_PARAMS = Path(__file__).with_name("map.yaml")


class Routing(YamlParams):
    defaults_file: ClassVar[Path] = DEFAULT_PARAMS
    defaults_at: ClassVar[tuple[str, ...]] = ("routing",)

    lane_changes: bool = Field(description="[-] routes may change to a left/right neighbour lane")
    lane_change_cost: float = Field(ge=0.0, description="[m] cost of one lane change")
    nearest_lane_max_distance: float = Field(
        gt=0.0,
        description="[m] a pose farther than this from every lane has no nearest lane (routes from poses)",
    )
    nearest_lane_max_heading_difference: float = Field(
        gt=0.0, le=3.1416, description="[rad] a lane pointing further away is not the pose's lane"
    )


class MapParams(YamlParams):
    defaults_file: ClassVar[Path] = DEFAULT_PARAMS

    waypoint_spacing: float = Field(
        gt=0.0,
        le=1.0,
        description="[m] largest distance between resampled lane waypoints; the centerline's own vertices"
        " are always kept",
    )
    default_lane_width: float = Field(gt=0.0, le=20.0, description="[m] lane width where the map gives none")
    default_speed_limit: float = Field(
        gt=0.0, le=100.0, description="[m/s] speed limit where the map gives none"
    )
    lanelet2_origin: tuple[float, float] | None = Field(
        description="[deg] (lat, lon) of the Lanelet2 UTM projector origin; null = mean of the file's nodes"
        " (--origin overrides)"
    )
    max_origin_distance: float = Field(
        gt=0.0, description="[m] a Lanelet2 node farther than this from the origin is an error"
    )
    routing: Routing = Field(description="[-] how routes are found")
