"""What the decision derives from its latched inputs and reuses across cycles: the route
frame of the route message and the index of the map message, each kept while the same
message object comes in. Both messages are immutable, so reusing them changes no result."""

from giveway.schemas.v1 import EgoRoute, MapLanes
from giveway.services.yield_decider.map_index import MapIndex
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame, route_frame


class DeciderMemo:
    """The last route frame and the last map index; carried by ``DeciderState``, so whoever
    holds the state (the node) owns them."""

    def __init__(self) -> None:
        self._frame: tuple[EgoRoute, float, RouteFrame] | None = None
        self._index: MapIndex | None = None

    def route_frame(self, route: EgoRoute, params: DeciderParams) -> RouteFrame:
        """The frame of ``route`` relative to its first waypoint, reused while the same route
        message comes in: the route is latched and changes far less often than the cycle runs."""
        if self._frame is not None and self._frame[0] is route and self._frame[1] == params.route_spacing:
            return self._frame[2]
        x0, y0, _ = route.waypoints[0]
        frame = route_frame(route, (x0, y0), params)
        self._frame = (route, params.route_spacing, frame)
        return frame

    def map_index(self, msg: MapLanes) -> MapIndex:
        """The index of ``msg``, reused while the same message object comes in."""
        if self._index is not None and self._index.msg is msg:
            return self._index
        self._index = MapIndex(msg)
        return self._index
