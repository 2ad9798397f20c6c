"""The map service's shell: publish the loaded map latched, answer route and nearest-lane queries."""

from giveway.runtime import Logger, Node, RuntimeConfig
from giveway.schemas.v1 import EgoRoute, NearestLaneReply, NearestLaneRequest, RouteRequest
from giveway.services.map.model import MapModel
from giveway.services.map.params import MapParams
from giveway.services.map.routing import ego_route, nearest_lane, route_lanes, route_poses

SERVICE = "map"


class MapNode:
    """Takes an already loaded model: a map that fails to load never reaches Zenoh."""

    def __init__(self, model: MapModel, params: MapParams, runtime: RuntimeConfig | None = None,
                 *, log: Logger | None = None) -> None:
        self.model = model
        self.params = params
        self.node = Node(SERVICE, runtime, log=log)
        for warning in model.warnings:
            self.node.diagnostics.warn(warning)
        self.node.queryable("map/route", self.on_route)
        self.node.queryable("map/nearest_lane", self.on_nearest_lane)
        lanes, stop_lines = model.to_messages()
        lanes_pub, stops_pub = self.node.publisher("map/lanes"), self.node.publisher("map/stop_lines")

        # The map has no time of its own: stamp 0 is "valid from the start". Both streams
        # are latched: the runtime keeps them for late joiners and puts them again every
        # few seconds.
        lanes_pub.put(lanes, stamp=0.0)
        stops_pub.put(stop_lines, stamp=0.0)
        counts = model.counts()
        self.node.log.info(
            "map_published",
            map=model.map_id,
            format=model.source_format,
            lanes=len(model.lanes),
            junction_lanes=sum(lane.is_junction for lane in model.lanes.values()),
            **{f"stop_lines_{k}": v for k, v in counts.items()},
            warnings=len(model.warnings),
            hash=lanes.content_hash[:12],
        )

    def on_route(self, request: RouteRequest) -> EgoRoute:
        options = self.params.routing
        if request.from_lane is not None and request.to_lane is not None:
            return ego_route(self.model, route_lanes(self.model, request.from_lane, request.to_lane, options))
        start, goal = request.from_pose, request.to_pose
        assert start is not None and goal is not None  # RouteRequest guarantees one complete form
        return route_poses(self.model, (start.x, start.y, start.yaw), (goal.x, goal.y, goal.yaw), options)

    def on_nearest_lane(self, request: NearestLaneRequest) -> NearestLaneReply:
        p = request.pose
        match = nearest_lane(self.model, p.x, p.y, p.yaw, request.max_distance, request.max_heading_difference)
        if match is None:
            return NearestLaneReply(lane=None)
        return NearestLaneReply(
            lane=match.lane,
            lateral_offset=match.lateral_offset,
            arc_length=max(match.arc_length, 0.0),
            heading_difference=match.heading_difference,
        )

    def run(self) -> None:
        self.node.run()
