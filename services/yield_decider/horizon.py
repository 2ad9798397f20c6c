"""The edge of perception: a priority vehicle just beyond ``perception_range`` could be there.

For every priority lane of ego's give-way line (``StopLine.right_of_way_lanes``), the point
where that lane, followed upstream, leaves the range around ego is where an unseen vehicle
could be; driving at the lanes' limits times ``edge_speed_factor``, it reaches the junction at
a known time. Ego yields when that is sooner after ego has left the conflict zone than a
crossing car may come after ego (``lead_time_threshold``) plus what braking to ego's speed
would cost it (the following window's closing time). Lanes whose junction entry is itself
beyond the range are left alone: ego cannot judge that junction yet, nor does any seen
agent count there.

Pure: no Zenoh, no clock.
"""

import math
from dataclasses import dataclass

import numpy as np

from giveway.schemas.v1 import EgoState, Lane
from giveway.services.yield_decider.area import Area
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.timing import EgoView, closing_time

MAX_UPSTREAM_LANES = 32  # lanes followed upstream from one priority lane


@dataclass(frozen=True)
class EdgeVehicle:
    """A vehicle that could be just beyond perception on a priority lane."""

    lane: str  # the priority lane it would arrive on
    distance: float  # [m] along the lanes from the edge of perception to the junction entry
    speed: float  # [m/s]
    arrival: float  # [s] at the junction entry
    ego_clear: float  # [s] when ego's front leaves the conflict zone
    window: float  # [s] how much later it must arrive

    @property
    def binding(self) -> bool:
        return self.arrival - self.ego_clear < self.window


def edge_vehicles(
    *,
    area: Area,
    view: EgoView,
    ego: EgoState,
    lanes: dict[str, Lane],
    route_lanes: frozenset[str],
    params: DeciderParams,
    s_index: np.ndarray,
) -> list[EdgeVehicle]:
    """One possible vehicle per priority lane whose upstream runs out of perception; none
    when ``perception_range`` is unset or the line names no priority lanes."""
    radius = params.perception_range
    priority = area.stop_line.right_of_way_lanes
    if radius is None or not priority:
        return []
    k = min(int(np.searchsorted(s_index, area.s_end, side="left")), len(view.arrival) - 1)
    ego_clear, ego_speed = float(view.arrival[k]), float(view.speed[k])
    if not math.isfinite(ego_clear):
        return []
    out = []
    for lane_id in priority:
        lane = lanes.get(lane_id)
        if lane is None or lane_id in route_lanes:
            continue
        found = _upstream_edge(lane, lanes=lanes, ego=ego, radius=radius, route_lanes=route_lanes)
        if found is None:
            continue
        distance, limit = found
        speed = limit * params.edge_speed_factor
        window = params.lead_time_threshold + float(closing_time(speed, ego_speed, params))
        out.append(
            EdgeVehicle(
                lane=lane_id,
                distance=distance,
                speed=speed,
                arrival=distance / speed,
                ego_clear=ego_clear,
                window=window,
            )
        )
    return out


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
        f"edge of perception ({radius:g} m): a vehicle unseen on priority lane {e.lane} could reach the"
        f" junction in {e.arrival:.1f} s at {e.speed:.1f} m/s, {e.arrival - e.ego_clear:.1f} s after ego"
        f" clears the conflict zone (needs {e.window:.1f} s)"
    )
