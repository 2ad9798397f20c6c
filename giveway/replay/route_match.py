"""The lanes a recorded track drove: its states matched onto the map's lane graph.

Each state may lie on several lanes (overlapping lanes inside a junction, lanes side by
side); the match is the sequence of lanes, connected through the map's successors, that
stays nearest the track overall (a Viterbi pass over the states). States farther than
``max_distance`` from every lane of a fitting heading (a track starting or ending off the
map's lanes) are left out; a track with no state on the map has no route.

Pure: numpy and stdlib.
"""

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from giveway.geometry import project, wrap_angle
from giveway.schemas.v1 import Lane, MapLanes

SWITCH_COST = 0.5  # [m] added per change of lane: between equally near lanes, the one kept


@dataclass(frozen=True)
class RouteMatch:
    lanes: list[str]  # the route, connected through successors, in driving order
    matched: int  # states on the map
    mean_distance: float  # [m] of the matched states from their lane


def lane_distances(lane: Lane, xy: np.ndarray, yaw: np.ndarray, max_heading: float) -> np.ndarray:
    """[m] (n,) of each state from the lane's polyline, inf where the lane's local heading is
    more than ``max_heading`` [rad] from the state's."""
    foot = project(xy, np.array([(x, y) for x, y, _ in lane.waypoints], dtype=float))
    off = np.abs(wrap_angle(foot.heading - yaw))
    return np.where(off <= max_heading, foot.distance, np.inf)


def _reach(lanes: dict[str, Lane], start: str, max_hops: int) -> dict[str, list[str]]:
    """Lanes reachable from ``start`` through successors within ``max_hops``, each with the
    lanes passed on the way (start excluded, the lane itself included)."""
    paths = {start: []}
    todo = deque([start])
    while todo:
        lid = todo.popleft()
        if len(paths[lid]) >= max_hops:
            continue
        for nxt in lanes[lid].successors:
            if nxt in lanes and nxt not in paths:
                paths[nxt] = [*paths[lid], nxt]
                todo.append(nxt)
    return paths


def match_route(
    xy: np.ndarray,
    yaw: np.ndarray,
    lanes: MapLanes,
    *,
    max_distance: float = 2.5,
    max_heading: float = math.pi / 4,
    max_hops: int = 4,
) -> RouteMatch | None:
    """The route of a track with positions ``xy`` ((n, 2) [m]) and headings ``yaw`` ((n,)
    [rad]) in time order; None when no state is within ``max_distance`` [m] of a lane of a
    heading within ``max_heading`` [rad]. Between two states the track may pass up to
    ``max_hops`` lanes."""
    by_id = {ln.id: ln for ln in lanes.lanes}
    ids = list(by_id)
    cost = np.stack([lane_distances(by_id[i], xy, yaw, max_heading) for i in ids], axis=1)
    cost[cost > max_distance] = np.inf
    on_map = np.flatnonzero(np.isfinite(cost).any(axis=1))
    if on_map.size == 0:
        return None
    reach = {i: _reach(by_id, i, max_hops) for i in ids}
    index = {lid: j for j, lid in enumerate(ids)}
    # Viterbi over the states on the map: best[j] = least total distance ending on lane j
    best = cost[on_map[0]].copy()
    back: list[np.ndarray] = []
    for n in on_map[1:]:
        step = np.full(len(ids), np.inf)
        came = np.full(len(ids), -1)
        for j in np.flatnonzero(np.isfinite(best)):
            for lid, passed in reach[ids[j]].items():
                k = index[lid]
                total = best[j] + cost[n, k] + SWITCH_COST * len(passed)
                if total < step[k]:
                    step[k], came[k] = total, j
        if not np.isfinite(step).any():  # a jump the graph does not connect: start afresh
            step, came = cost[n].copy(), np.full(len(ids), -2)
        best = step
        back.append(came)
    return _route(best, back, ids, reach, cost[on_map], len(on_map))


def _route(best, back, ids, reach, cost, matched) -> RouteMatch:
    j = int(np.argmin(best))
    chain = [j]
    for came in reversed(back):
        prev = int(came[chain[-1]])
        if prev == -2:  # the graph's gap: keep the part after it
            break
        chain.append(prev)
    chain.reverse()
    route = [ids[chain[0]]]
    for prev, cur in zip(chain, chain[1:], strict=False):
        if prev != cur:
            route += reach[ids[prev]][ids[cur]]
    states = cost[-len(chain):]
    mean = float(np.mean(states[np.arange(len(chain)), chain]))
    return RouteMatch(lanes=route, matched=matched, mean_distance=mean)
