"""What the decision derives from its latched inputs and reuses across cycles: the route
frame of the route message, the index of the map message, the give-way lines along the
route and ego's speed envelope along it, each kept while the same message objects come in.
The messages are immutable, so reusing them changes no result."""

from collections.abc import Callable
from typing import Any, TypeVar

from giveway.schemas.v1 import EgoRoute, Lane, MapLanes, StopLines
from giveway.services.yield_decider.area import LineArea, line_areas
from giveway.services.yield_decider.map_index import MapIndex
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame, route_frame

T = TypeVar("T")


class DeciderMemo:
    """What the decision derived last from its latched inputs (``kept``); carried by
    ``DeciderState``, so whoever holds the state (the node) owns it."""

    def __init__(self) -> None:
        self._kept: dict[str, tuple[tuple[object, ...], tuple, Any]] = {}

    def route_frame(self, route: EgoRoute, params: DeciderParams) -> RouteFrame:
        """The frame of ``route`` relative to its first waypoint, reused while the same route
        message comes in: the route is latched and changes far less often than the cycle runs."""
        x0, y0, _ = route.waypoints[0]
        return self.kept(
            "route_frame", (route,), lambda: route_frame(route, (x0, y0), params), values=(params.route_spacing,)
        )

    def map_index(self, msg: MapLanes) -> MapIndex:
        """The index of ``msg``, reused while the same message object comes in."""
        return self.kept("map_index", (msg,), lambda: MapIndex(msg))

    def line_areas(
        self, frame: RouteFrame, *, stop_lines: StopLines, lanes: dict[str, Lane], params: DeciderParams
    ) -> list[LineArea]:
        """The give-way lines along ``frame`` (``area.line_areas``), reused while the same
        frame, stop lines, lanes and parameters come in."""
        return self.kept(
            "line_areas",
            (frame, stop_lines, lanes, params),
            lambda: line_areas(frame, stop_lines=stop_lines, lanes=lanes, params=params),
        )

    def kept(self, name: str, inputs: tuple[object, ...], make: Callable[[], T], *, values: tuple = ()) -> T:
        """``make()``, reused under ``name`` while the same objects ``inputs`` (the very objects:
        messages, the frame, the parameters) and equal ``values`` come in."""
        hit = self._kept.get(name)
        if hit is not None and hit[1] == values and all(a is b for a, b in zip(hit[0], inputs, strict=True)):
            return hit[2]
        made = make()
        self._kept[name] = (inputs, values, made)
        return made
