"""Lanelet2 OSM -> MapModel through the ``lanelet2`` package (Lanelet2 and Autoware tagging).

Lanes are the lanelets a vehicle may pass (Germany vehicle rules), one lane per
passable direction; following and left/right lane-change relations come from
lanelet2's RoutingGraph, so a route over this model is a route lanelet2 would take.
"""

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from giveway.geometry import project
from giveway.services.map.model import (
    LaneData,
    MapLoadError,
    MapModel,
    StopLineData,
    lane_waypoints,
    pose_on_lane,
)
from giveway.services.map.params import MapParams

# Sign types (TrafficSign.type(), the sign line's subtype) that mean give way / stop.
# German StVO codes as Lanelet2 tags them, US MUTCD codes, and Autoware's names.
YIELD_SIGNS = {"de205", "usr1-2", "yield", "yield_sign", "give_way"}
STOP_SIGNS = {"de206", "usr1-1", "stop", "stop_sign"}
# A stop line projecting farther than this from its lane's centerline does not belong to it.
MAX_STOP_LINE_OFFSET = 10.0  # [m]


def load_lanelet2(path: Path, params: MapParams) -> MapModel:
    import lanelet2
    import lanelet2.traffic_rules as tr

    lmap, warnings = _read_map(path, params)
    rules = tr.create(tr.Locations.Germany, tr.Participants.Vehicle)
    lanes_ll, intact = _passable_lanes(lmap, rules, warnings)
    if not lanes_ll:
        raise MapLoadError(f"{path}: no lanelet a vehicle may drive on")

    # A lanelet without a bound crashes lanelet2's RoutingGraph: route over the intact ones only.
    routable = lmap if len(intact) == len(lmap.laneletLayer) else lanelet2.core.createSubmapFromLanelets(intact)
    graph = lanelet2.routing.RoutingGraph(
        routable, rules, [lanelet2.routing.RoutingCostDistance(params.routing.lane_change_cost)]
    )
    lanes, centerlines = _lanes(lanes_ll, graph=graph, rules=rules, params=params, warnings=warnings)
    stops = _stop_lines(lanes_ll, centerlines=centerlines, core=lanelet2.core, warnings=warnings)

    def router(from_lane: str, to_lane: str, lane_changes: bool, _keep_alive=(lmap, routable)) -> list[str] | None:
        found = graph.shortestPath(lanes_ll[from_lane], lanes_ll[to_lane], 0, lane_changes)
        return None if found is None else [_lane_id(x) for x in found]

    return MapModel(
        map_id=_map_id(path),
        lanes=lanes,
        stop_lines=list(stops.values()),
        warnings=warnings,
        source_format="lanelet2",
        router=router,
    )


def _read_map(path: Path, params: MapParams):  # -> (lanelet2 map, warnings)
    """The map projected around the origin (``params.lanelet2_origin`` or the nodes' mean),
    in Autoware's local coordinates where the file has them; lanelet2's complaints as warnings."""
    import lanelet2
    from lanelet2.io import Origin
    from lanelet2.projection import UtmProjector

    nodes = _read_nodes(path)
    local = nodes["local"]
    origin = params.lanelet2_origin or nodes["mean"]
    if not local:
        _check_origin(origin, nodes["latlon"], params.max_origin_distance)
    try:
        lmap, errors = lanelet2.io.loadRobust(str(path), UtmProjector(Origin(*origin)))
    except RuntimeError as exc:
        raise MapLoadError(f"{path}: lanelet2 cannot read it: {' '.join(str(exc).split())}") from None
    warnings = [f"lanelet2: {e.strip()}" for e in errors if e.strip() and not e.startswith("Errors ocurred")]
    if local:
        # Autoware maps carry metric coordinates in local_x/local_y (MGRS grid); lat/lon may be dummies.
        for p in lmap.pointLayer:
            if "local_x" in p.attributes and "local_y" in p.attributes:
                p.x = float(p.attributes["local_x"])
                p.y = float(p.attributes["local_y"])
    return lmap, warnings


def _passable_lanes(lmap, rules, warnings: list[str]):  # -> (lane id -> lanelet, intact lanelets)
    """One lane per direction a vehicle may pass, of the lanelets with both bounds."""
    lanes_ll = {}
    computed_centerlines = 0
    intact = []
    for ll in lmap.laneletLayer:
        if len(ll.leftBound) < 2 or len(ll.rightBound) < 2:
            side = "left" if len(ll.leftBound) < 2 else "right"
            warnings.append(f"lanelet {ll.id}: {side} bound missing or shorter than 2 points; lanelet dropped")
            continue
        intact.append(ll)
        for lane_ll in (ll, ll.invert()):
            if rules.canPass(lane_ll):
                lanes_ll[_lane_id(lane_ll)] = lane_ll
        if ll.centerline.id == 0:
            computed_centerlines += 1
    if computed_centerlines:
        warnings.append(f"{computed_centerlines} lanelets have no centerline in the file; computed from their bounds")
    return lanes_ll, intact


def _lanes(lanes_ll: dict, *, graph, rules, params: MapParams, warnings: list[str]):
    """(lane id -> LaneData, lane id -> centerline): relations from the routing graph."""
    lanes: dict[str, LaneData] = {}
    centerlines: dict[str, np.ndarray] = {}
    for lane_id, ll in lanes_ll.items():
        center = np.array([(p.x, p.y) for p in ll.centerline])
        centerlines[lane_id] = center
        waypoints, coarse = lane_waypoints(center, params.waypoint_spacing)
        if coarse:
            warnings.append(f"lanelet {lane_id}: {coarse}")
        left, right = graph.left(ll), graph.right(ll)
        lanes[lane_id] = LaneData(
            id=lane_id,
            waypoints=waypoints,
            successors=tuple(_lane_id(x) for x in graph.following(ll) if _lane_id(x) in lanes_ll),
            predecessors=tuple(_lane_id(x) for x in graph.previous(ll) if _lane_id(x) in lanes_ll),
            left=_lane_id(left) if left is not None and _lane_id(left) in lanes_ll else None,
            right=_lane_id(right) if right is not None and _lane_id(right) in lanes_ll else None,
            speed_limit=_speed_limit(ll, rules, params),
            width=_width(ll, center, params),
            is_junction=_in_junction(ll, graph),
        )
    return lanes, centerlines


def _stop_lines(
    lanes_ll: dict, *, centerlines: dict[str, np.ndarray], core, warnings: list[str]
) -> dict[str, StopLineData]:
    """A stop line per lane and regulatory element that makes it give way or stop."""
    stops: dict[str, StopLineData] = {}
    for lane_id, ll in lanes_ll.items():
        for reg in ll.regulatoryElements:
            found = _stop_of(reg, ll, core)
            if found is None:
                continue
            kind, line, row = found
            point = None if line is None else np.mean([(p.x, p.y) for p in line], axis=0)
            pose, offset = pose_on_lane(centerlines[lane_id], point)
            if offset > MAX_STOP_LINE_OFFSET:
                warnings.append(
                    f"stop line {line.id} of regulatory element {reg.id} lies {offset:.0f} m from lanelet "
                    f"{lane_id}; the lanelet's end is used"
                )
                pose, _ = pose_on_lane(centerlines[lane_id], None)
            sid = f"stop:{lane_id}:{reg.id}"
            stops[sid] = StopLineData(
                id=sid,
                lane=lane_id,
                pose=pose,
                kind=kind,
                source=str(reg.id),
                right_of_way_lanes=None if row is None else tuple(x for x in row if x in lanes_ll),
            )
    return stops


def _stop_of(reg, ll, core):  # -> (kind, stop line or None, right-of-way lane ids or None) | None
    if isinstance(reg, core.RightOfWay):
        if ll.id not in {x.id for x in reg.yieldLanelets()}:
            return None
        return "yield", reg.stopLine, tuple(_lane_id(x) for x in reg.rightOfWayLanelets())
    if isinstance(reg, core.TrafficLight):
        return "traffic_light", reg.stopLine, None
    if isinstance(reg, core.AllWayStop):
        for member, line in zip(reg.lanelets(), reg.stopLines(), strict=False):
            if member.id == ll.id:
                return "all_way_stop", line, None
        return "all_way_stop", None, None
    if isinstance(reg, core.TrafficSign) and type(reg).__name__ == "TrafficSign":
        sign = str(reg.type()).lower()
        kind = "yield" if sign in YIELD_SIGNS else "stop" if sign in STOP_SIGNS else None
        if kind is None:
            return None
        lines = list(reg.refLines())
        return kind, (lines[0] if lines else None), None
    return None


def _lane_id(ll) -> str:
    return f"{ll.id}_inv" if ll.inverted() else str(ll.id)


def _speed_limit(ll, rules, params: MapParams) -> float:
    tagged = ll.attributes["speed_limit"] if "speed_limit" in ll.attributes else None  # Autoware, km/h
    try:
        if tagged is not None and float(tagged) > 0:
            return min(float(tagged) / 3.6, 100.0)
    except ValueError:
        pass
    mps = float(rules.speedLimit(ll).speedLimitMPS)
    return min(mps, 100.0) if math.isfinite(mps) and mps > 0 else params.default_speed_limit


def _width(ll, center: np.ndarray, params: MapParams) -> float:
    left = np.array([(p.x, p.y) for p in ll.leftBound])
    right = np.array([(p.x, p.y) for p in ll.rightBound])
    width = float(np.mean(project(center, left).distance + project(center, right).distance))
    return min(width, 20.0) if width > 0.1 else params.default_lane_width


def _in_junction(ll, graph) -> bool:
    """Whether the lanelet lies inside a junction: Lanelet2 has no junction tag, Autoware marks
    intersection lanelets with ``turn_direction``, and maps as public datasets ship them carry
    neither; so also every lanelet whose area overlaps another's that is none of its
    predecessors, successors or neighbours (lanelet2's routing graph: ``conflicting``)."""
    return "turn_direction" in ll.attributes or len(graph.conflicting(ll)) > 0


def _map_id(path: Path) -> str:
    return path.stem[:128] or "map"


def _read_nodes(path: Path) -> dict:
    if not path.is_file():
        raise MapLoadError(f"map file {path} does not exist")
    latlon = []
    local = False
    try:
        for _, elem in ET.iterparse(path, events=("end",)):
            if elem.tag == "node":
                lat, lon = elem.get("lat"), elem.get("lon")
                if lat is not None and lon is not None:
                    latlon.append((float(lat), float(lon)))
                if not local and any(t.get("k") == "local_x" for t in elem.iter("tag")):
                    local = True
            elif elem.tag in ("way", "relation"):
                elem.clear()
    except ET.ParseError as exc:
        raise MapLoadError(f"{path} is not valid XML: {exc}") from None
    except ValueError as exc:
        raise MapLoadError(f"{path}: a node has a non-numeric lat/lon: {exc}") from None
    if not latlon:
        raise MapLoadError(f"{path} has no nodes with lat/lon: not a Lanelet2 OSM map")
    arr = np.array(latlon)
    return {"latlon": arr, "mean": (float(arr[:, 0].mean()), float(arr[:, 1].mean())), "local": local}


def _check_origin(origin: tuple[float, float], latlon: np.ndarray, limit: float) -> None:
    lat0, lon0 = map(math.radians, origin)
    lat, lon = np.radians(latlon[:, 0]), np.radians(latlon[:, 1])
    a = np.sin((lat - lat0) / 2) ** 2 + math.cos(lat0) * np.cos(lat) * np.sin((lon - lon0) / 2) ** 2
    far = float(np.max(2 * 6_371_000.0 * np.arcsin(np.sqrt(np.clip(a, 0, 1)))))
    if far > limit:
        mean = latlon.mean(axis=0)
        raise MapLoadError(
            f"origin {origin[0]},{origin[1]} is {far / 1000:.0f} km from the map's nodes "
            f"(limit {limit / 1000:.0f} km); the map lies around {mean[0]:.4f},{mean[1]:.4f}: "
            f"pass --origin LAT,LON near it"
        )
