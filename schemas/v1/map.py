"""HD-map streams: lanes as waypoint sequences and stop lines (paper section 3, M = L ∪ S)."""

from typing import Annotated, Literal

from pydantic import Field

from giveway.schemas.v1.common import (
    MAX_LANES,
    MAX_STOP_LINES,
    MAX_WAYPOINTS_PER_LANE,
    Identifier,
    Message,
    Pose,
    Waypoint,
)

StopLineKind = Literal["yield", "stop", "traffic_light", "all_way_stop"]


class Lane(Message):
    id: Identifier
    waypoints: Annotated[
        list[Waypoint],
        Field(min_length=2, max_length=MAX_WAYPOINTS_PER_LANE, description="centerline (x [m], y [m], yaw [rad])"),
    ]
    successors: Annotated[list[Identifier], Field(max_length=64)] = []
    predecessors: Annotated[list[Identifier], Field(max_length=64)] = []
    left: Identifier | None = Field(default=None, description="lane to the left, same direction")
    right: Identifier | None = Field(default=None, description="lane to the right, same direction")
    speed_limit: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False, description="[m/s]")]
    width: Annotated[float, Field(gt=0.0, le=20.0, allow_inf_nan=False, description="[m]")]
    is_junction: bool = Field(default=False, description="lane lies inside a junction / intersection area")


class MapLanes(Message):
    map_id: Identifier
    content_hash: Annotated[str, Field(min_length=8, max_length=128, description="hash of the lanes and stop lines")]
    frame: Identifier = "map"
    lanes: Annotated[list[Lane], Field(min_length=1, max_length=MAX_LANES)]


class StopLine(Message):
    id: Identifier
    lane: Identifier = Field(description="the lane this stop line ends")
    pose: Pose
    kind: StopLineKind
    source: Identifier = Field(description="map element the line comes from (regulatory element, SUMO lane)")
    right_of_way_lanes: Annotated[list[Identifier], Field(max_length=256)] | None = Field(
        default=None, description="lanes with priority over this one, where the map states it (informative)"
    )
    yield_links: Annotated[list[Identifier], Field(max_length=64)] | None = Field(
        default=None,
        description="successor lanes whose link gives way here (e.g. only the left turn of a main-road lane); "
        "None: every link leaving the lane",
    )
    right_of_way_by_link: (
        Annotated[dict[Identifier, Annotated[list[Identifier], Field(max_length=256)]], Field(max_length=64)] | None
    ) = Field(
        default=None,
        description="per link leaving the lane (keyed by its successor lane), the lanes with priority over that "
        "link, where the map states it: a minor road's straight link gives way to the main road, its left turn "
        "to the oncoming minor road as well; None: right_of_way_lanes for every link (since 1.1)",
    )


class StopLines(Message):
    map_id: Identifier
    content_hash: Annotated[str, Field(min_length=8, max_length=128)]
    stop_lines: Annotated[list[StopLine], Field(max_length=MAX_STOP_LINES)]


def same_map(a: MapLanes | StopLines, b: MapLanes | StopLines) -> bool:
    """Whether two map messages describe the same map version (same ``map_id`` and
    ``content_hash``): a consumer keeps what it built from the first, as the map service
    republishes its latched map periodically."""
    return (a.map_id, a.content_hash) == (b.map_id, b.content_hash)
