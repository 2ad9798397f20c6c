"""Map service: Lanelet2 / SUMO / YAML maps as lanes (waypoints) and stop lines, routing.

Public API (pure, no Zenoh)::

    model = load_map("map.osm", MapParams(lanelet2_origin=(49.0, 8.4)))
    lanes_msg, stops_msg = model.to_messages()
    route = ego_route(model, route_lanes(model, "E0_0", "E3_0"))
"""

from giveway.services.map.loader import load_map
from giveway.services.map.model import LaneData, MapLoadError, MapModel, StopLineData, content_hash
from giveway.services.map.params import MapParams
from giveway.services.map.routing import (
    LaneMatch,
    RouteError,
    ego_route,
    nearest_lane,
    route_lanes,
    route_poses,
)

__all__ = [
    "LaneData",
    "LaneMatch",
    "MapLoadError",
    "MapModel",
    "MapParams",
    "RouteError",
    "StopLineData",
    "content_hash",
    "ego_route",
    "load_map",
    "nearest_lane",
    "route_lanes",
    "route_poses",
]
