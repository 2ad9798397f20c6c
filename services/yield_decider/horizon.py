"""The edge of perception: a priority vehicle just beyond ``perception_range`` could be there.

For every lane with priority over ego's link at its give-way line (``Area.priority_lanes``), the point
where that lane, followed upstream, leaves the range around ego is where an unseen vehicle
could be; driving at the lanes' limits times ``edge_speed_factor``, it reaches the junction at
a known time. Where its way through the junction comes closest to ego's route in the conflict
zone is the conflict point: ego yields when that vehicle would come there less than
``time_threshold`` after ego (a crossing), or, where it would drive ego's way there (within
``follow_heading``: a merge), less than ``follow_time_threshold`` plus what braking to ego's
speed would cost it (the following window's closing time) — the windows of a seen agent.
Lanes whose junction entry is itself beyond the range are left alone: ego cannot judge that
junction yet, nor does any seen agent count there.

Pure: no Zenoh, no clock.
"""

import math
from dataclasses import dataclass

import numpy as np

from giveway.schemas.v1 import EgoState, Lane
from giveway.services.yield_decider.area import Area
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame
from giveway.services.yield_decider.timing import EgoView, closing_time

MAX_UPSTREAM_LANES = 32  # lanes followed upstream from one priority lane


@dataclass(frozen=True)
class EdgeVehicle:
    """A vehicle that could be just beyond perception on a priority lane."""

    lane: str  # the priority lane it would arrive on
    distance: float  # [m] along the lanes from the edge of perception to the junction entry
    speed: float  # [m/s]
    arrival: float  # [s] at the conflict point
    ego_clear: float  # [s] when ego's front reaches the conflict point
    window: float  # [s] how much later it must arrive
    merging: bool  # it would drive ego's way there

    @property
    def binding(self) -> bool:
        return self.arrival - self.ego_clear < self.window


def edge_vehicles(
    *,
    area: Area,
    view: EgoView,
    ego: EgoState,
    lanes: dict[str, Lane],
    frame: RouteFrame,
    params: DeciderParams,
) -> list[EdgeVehicle]:
    """One possible vehicle per priority lane whose upstream runs out of perception; none
    when ``perception_range`` is unset or the line names no priority lanes."""
    radius = params.perception_range
    priority = area.priority_lanes
    if radius is None or not priority:
        return []
    route_lanes = frame.lanes
    k0 = int(np.searchsorted(frame.s, area.s_stop, side="left"))
    k1 = min(int(np.searchsorted(frame.s, area.s_end, side="right")), len(frame.s))
    if k0 >= k1:
        return []
    out = []
    for lane_id in sorted(priority):
        lane = lanes.get(lane_id)
        if lane is None or lane_id in route_lanes:
            continue
        found = _upstream_edge(lane, lanes=lanes, ego=ego, radius=radius, route_lanes=route_lanes)
        if found is None:
            continue
        k, merging, inside = _conflict_point(lane, lanes=lanes, frame=frame, k0=k0, k1=k1, params=params)
        ego_at = float(view.arrival[k])
        if not math.isfinite(ego_at):
            continue
        distance, limit = found
        speed = limit * params.edge_speed_factor
        window = (
            params.follow_time_threshold + float(closing_time(speed, float(view.speed[k]), params))
            if merging
            else params.time_threshold
        )
        out.append(
            EdgeVehicle(
                lane=lane_id,
                distance=distance,
                speed=speed,
                arrival=distance / speed + inside / params.edge_speed_factor,
                ego_clear=ego_at,
                window=window,
                merging=merging,
            )
        )
    return out


def _conflict_point(
    lane: Lane, *, lanes: dict[str, Lane], frame: RouteFrame, k0: int, k1: int, params: DeciderParams
) -> tuple[int, bool, float]:
    """The first route index in [k0, k1) within ``intersect_distance`` of ``lane``'s way
    through the junction (two generations of successors; its end if it has none), else the
    closest one; whether it drives ego's way there, and the time [s] from the lane's end to
    there at the way's limits."""
    ways = []
    for succ in lane.successors:
        if succ in lanes:
            ways.append(lanes[succ])
            ways += [lanes[x] for x in lanes[succ].successors if x in lanes and lanes[succ].is_junction]
    end = lane.waypoints[-1]
    rows = [(w[0], w[1], w[2], ln.speed_limit) for ln in ways for w in ln.waypoints] or [(*end, lane.speed_limit)]
    pts = np.asarray(rows, dtype=float)
    route = frame.xy[k0:k1]
    d = np.hypot(
        route[:, None, 0] - (pts[None, :, 0] - frame.origin[0]), route[:, None, 1] - (pts[None, :, 1] - frame.origin[1])
    )
    near = d.min(axis=1) <= params.intersect_distance
    i = int(np.argmax(near)) if near.any() else int(np.argmin(d.min(axis=1)))
    j = int(np.argmin(d[i]))
    k = k0 + i
    turn = abs(math.remainder(float(pts[j, 2]) - float(frame.yaw[k]), 2 * math.pi))
    inside = math.hypot(float(pts[j, 0]) - end[0], float(pts[j, 1]) - end[1]) / float(pts[j, 3])
    return k, turn < params.follow_heading, inside


def _upstream_edge(
    lane: Lane, *, lanes: dict[str, Lane], ego: EgoState, radius: float, route_lanes: frozenset[str]
) -> tuple[float, float] | None:
    """(distance along the lanes from the edge of perception to ``lane``'s end, the lowest
    speed limit on the way) on the shortest way upstream that leaves the range; None when the
    lane's end is already beyond it or every way upstream ends (or joins ego's route) inside."""
    end = lane.waypoints[-1]
    if math.hypot(end[0] - ego.pose.x, end[1] - ego.pose.y) > radius:
        return None
    best: tuple[float, float] | None = None
    stack: list[tuple[Lane, float, float]] = [(lane, 0.0, lane.speed_limit)]
    seen = 0
    while stack and seen < MAX_UPSTREAM_LANES:
        current, behind, limit = stack.pop()
        seen += 1
        limit = min(limit, current.speed_limit)
        pts = np.asarray([(w[0], w[1]) for w in current.waypoints[::-1]], dtype=float)
        gaps = np.hypot(*np.diff(pts, axis=0).T)
        along = behind + np.concatenate(([0.0], np.cumsum(gaps)))
        outside = np.hypot(pts[:, 0] - ego.pose.x, pts[:, 1] - ego.pose.y) > radius
        if outside.any():
            i = int(np.argmax(outside))
            d = float(along[i])
            if best is None or d < best[0]:
                best = (d, limit)
            continue
        for p in current.predecessors:
            if p in lanes and p not in route_lanes:
                stack.append((lanes[p], float(along[-1]), limit))
    return best


def reason(edges: list[EdgeVehicle], radius: float) -> str:
    """The Yield reason for the binding edge vehicles."""
    e = min(edges, key=lambda x: x.arrival - x.ego_clear)
    return (
        f"edge of perception ({radius:g} m): a vehicle unseen on priority lane {e.lane} could reach ego's"
        f" path in {e.arrival:.1f} s at {e.speed:.1f} m/s, {e.arrival - e.ego_clear:.1f} s after ego"
        f" {'merges' if e.merging else 'crosses'} (needs {e.window:.1f} s)"
    )
