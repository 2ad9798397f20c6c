"""Lane routes over a MapModel and ego's path along them (EgoRoute), nearest-lane matching.

A map loaded from Lanelet2 routes with lanelet2's own RoutingGraph (so routes equal
``RoutingGraph.shortestPath``); any other map, or one rebuilt from messages, with a
Dijkstra search whose costs follow lanelet2's RoutingCostDistance: half the length
of both lanes to go on to a successor, ``lane_change_cost`` for a lane change.
"""

import heapq
import itertools
from dataclasses import dataclass

import numpy as np

from giveway.geometry import Array, arc_lengths, point_at, project, wrap_angle
from giveway.schemas.v1 import EgoRoute
from giveway.services.map.model import MapModel
from giveway.services.map.params import Routing

DEFAULT_ROUTING = Routing()


class RouteError(ValueError):
    """No route: unknown lane, unreachable goal, pose off the map."""


def route_lanes(model: MapModel, from_lane: str, to_lane: str, options: Routing = DEFAULT_ROUTING) -> list[str]:
    """Cheapest lane sequence ``from_lane .. to_lane`` (both included)."""
    for lane_id in (from_lane, to_lane):
        if lane_id not in model.lanes:
            raise RouteError(f"unknown lane {lane_id!r}")
    if model.router is not None:
        found = model.router(from_lane, to_lane, options.lane_changes)
        if found is None:
            raise RouteError(f"lane {to_lane!r} cannot be reached from {from_lane!r}")
        return found
    length = {k: lane.length for k, lane in model.lanes.items()}
    best = {from_lane: 0.0}
    parent: dict[str, str] = {}
    tie = itertools.count()
    heap = [(0.0, next(tie), from_lane)]
    while heap:
        cost, _, lane_id = heapq.heappop(heap)
        if lane_id == to_lane:
            path = [lane_id]
            while path[-1] in parent:
                path.append(parent[path[-1]])
            return path[::-1]
        if cost > best.get(lane_id, np.inf):
            continue
        lane = model.lanes[lane_id]
        steps = [(s, (length[lane_id] + length[s]) / 2.0) for s in lane.successors if s in model.lanes]
        if options.lane_changes:
            steps += [(n, options.lane_change_cost) for n in (lane.left, lane.right) if n in model.lanes]
        for nxt, step in steps:
            c = cost + step
            if c < best.get(nxt, np.inf):
                best[nxt] = c
                parent[nxt] = lane_id
                heapq.heappush(heap, (c, next(tie), nxt))
    raise RouteError(f"lane {to_lane!r} cannot be reached from {from_lane!r}")


def path_of_lanes(model: MapModel, lane_ids: list[str]) -> tuple[Array, list[str], Array]:
    """Waypoints ``(N, 3)`` of a lane sequence, the lane of each and its arc length on that lane [m].

    Consecutive successors are joined (the shared end point kept once); a lane
    change leaves the first lane half way along and joins its neighbour there.
    """
    points: list[Array] = []
    owners: list[str] = []
    lane_s: list[Array] = []
    enter_s = 0.0
    for i, lane_id in enumerate(lane_ids):
        lane = model.lanes[lane_id]
        s = lane.arc_length
        nxt = lane_ids[i + 1] if i + 1 < len(lane_ids) else None
        changes = nxt is not None and nxt in (lane.left, lane.right)
        leave_s = min(max(enter_s, s[-1] / 2.0), s[-1]) if changes else s[-1]
        keep = (s >= enter_s - 1e-9) & (s <= leave_s + 1e-9)
        wp, ws = lane.waypoints[keep], s[keep]
        if points and len(wp) and np.hypot(*(wp[0, :2] - points[-1][-1, :2])) < 1e-6:
            wp, ws = wp[1:], ws[1:]
        if len(wp):
            points.append(wp)
            lane_s.append(ws)
            owners += [lane_id] * len(wp)
        if changes:
            target = model.lanes[nxt]
            enter_s = float(project(lane.waypoints[keep][-1:, :2], target.waypoints).arc_length[0])
        else:
            enter_s = 0.0
    return np.vstack(points), owners, np.concatenate(lane_s)


def ego_route(model: MapModel, lane_ids: list[str], stamp: float = 0.0,
              start_s: float = 0.0, end_s: float | None = None) -> EgoRoute:
    """EgoRoute along ``lane_ids`` from ``start_s`` on the first lane to ``end_s`` on the last [m].

    The route begins and ends exactly there (interpolated), waypoints in between are the lanes'.
    """
    wp, owners, lane_s = path_of_lanes(model, lane_ids)
    s = arc_lengths(wp[:, :2])
    # Path and lane arc length advance together within one lane's block of waypoints.
    lo = float(np.clip(start_s - lane_s[0] + s[0], 0.0, s[-1]))
    begin = len(owners) - 1  # where the last lane's block begins (a loop may visit it twice)
    while begin > 0 and owners[begin - 1] == owners[-1]:
        begin -= 1
    hi = s[-1] if end_s is None else float(np.clip(end_s - lane_s[begin] + s[begin], lo, s[-1]))
    inner = np.flatnonzero((s > lo + 1e-6) & (s < hi - 1e-6))
    ends = point_at(wp[:, :2], np.array([lo, hi]))
    first = int(np.searchsorted(s, lo, side="right")) - 1
    last = min(int(np.searchsorted(s, hi, side="left")), len(s) - 1)
    if hi - lo < 1e-6:  # EgoRoute needs two points: a start on the goal gets a 1 mm stub
        ends[1, :2] += 1e-3 * np.array([np.cos(ends[0, 2]), np.sin(ends[0, 2])])
        hi = lo + 1e-3
    points = np.vstack([ends[:1], wp[inner], ends[1:]])
    return EgoRoute(
        stamp=stamp,
        waypoints=[(float(x), float(y), float(yaw)) for x, y, yaw in points],
        lane_ids=[owners[max(first, 0)], *(owners[i] for i in inner), owners[last]],
        arc_length=[0.0, *(float(s[i] - lo) for i in inner), float(hi - lo)],
    )


@dataclass(frozen=True)
class LaneMatch:
    lane: str
    lateral_offset: float  # [m], left positive
    arc_length: float  # [m] along the lane
    heading_difference: float  # [rad], pose yaw minus lane yaw
    distance: float  # [m]


def nearest_lane(model: MapModel, x: float, y: float, yaw: float,
                 max_distance: float | None = None, max_heading_difference: float | None = None) -> LaneMatch | None:
    """The closest lane within ``max_distance`` whose direction is within ``max_heading_difference``
    (each by default the map parameters' ``routing.nearest_lane_max_*``)."""
    if max_distance is None:
        max_distance = DEFAULT_ROUTING.nearest_lane_max_distance
    if max_heading_difference is None:
        max_heading_difference = DEFAULT_ROUTING.nearest_lane_max_heading_difference
    best: LaneMatch | None = None
    p = np.array([[x, y]])
    for lane in model.lanes.values():
        wp = lane.waypoints
        lo, hi = wp[:, :2].min(axis=0) - max_distance, wp[:, :2].max(axis=0) + max_distance
        if not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1]):
            continue
        proj = project(p, wp)
        dist = float(proj.distance[0])
        dyaw = float(wrap_angle(yaw - float(proj.heading[0])))
        if dist > max_distance or abs(dyaw) > max_heading_difference:
            continue
        # Among lanes that share the point (a lane's end and its successor's start), prefer the
        # better aligned one, then the one the pose is inside of rather than at the end of.
        key = (round(dist, 3), abs(dyaw))
        if best is None or key < (round(best.distance, 3), abs(best.heading_difference)):
            best = LaneMatch(lane.id, float(proj.lateral[0]), float(proj.arc_length[0]), dyaw, dist)
    return best


def route_poses(model: MapModel, start: tuple[float, float, float], goal: tuple[float, float, float],
                options: Routing = DEFAULT_ROUTING, stamp: float = 0.0) -> EgoRoute:
    """Ego's path from a start pose to a goal pose, both matched to their nearest lanes."""
    a = nearest_lane(model, *start, options.nearest_lane_max_distance, options.nearest_lane_max_heading_difference)
    b = nearest_lane(model, *goal, options.nearest_lane_max_distance, options.nearest_lane_max_heading_difference)
    if a is None or b is None:
        which = "start" if a is None else "goal"
        raise RouteError(
            f"{which} pose is not on any lane (within {options.nearest_lane_max_distance} m and "
            f"{options.nearest_lane_max_heading_difference} rad)"
        )
    if a.lane == b.lane and b.arc_length >= a.arc_length:
        return ego_route(model, [a.lane], stamp, a.arc_length, b.arc_length)
    if a.lane == b.lane:
        # Goal behind the start on the same lane: go round, via the lane's successors.
        for succ in model.lanes[a.lane].successors:
            try:
                tail = route_lanes(model, succ, b.lane, options)
            except RouteError:
                continue
            return ego_route(model, [a.lane, *tail], stamp, a.arc_length, b.arc_length)
        raise RouteError(f"goal lies behind the start on lane {a.lane!r} and no loop leads back to it")
    lanes = route_lanes(model, a.lane, b.lane, options)
    return ego_route(model, lanes, stamp, a.arc_length, b.arc_length)
