"""Yield-area discovery (paper 4.1): the first give-way stop line on ego's route within the
planning horizon whose conflict zone ego has not left, placed along the route."""

from dataclasses import dataclass

import numpy as np

from giveway import geometry
from giveway.schemas.v1 import Lane, StopLine, StopLines
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame


@dataclass(frozen=True)
class Area:
    """The give-way area: its stop line, where the line and the conflict zone lie along the
    route, and how far ego's front is from the line."""

    stop_line: StopLine
    s_stop: float  # [m] along the route
    s_end: float  # [m] end of the conflict zone along the route
    distance: float  # [m] ego's front bumper to the stop line, negative once past
    lanes_before: frozenset[str]  # route lanes up to the stop line


def find_area(
    frame: RouteFrame,
    *,
    s_ego: float,
    stop_lines: StopLines,
    lanes: dict[str, Lane],
    params: DeciderParams,
    front: float = 0.0,
) -> Area | None:
    """The first give-way stop line on the route within the horizon whose conflict zone ego's
    centre ``s_ego`` is not past; ``distance`` is from ego's front bumper, ``front`` [m] ahead
    of the centre, to the line."""
    kinds = set(params.yield_kinds)
    best: Area | None = None
    ids = frame.lane_ids
    for line in stop_lines.stop_lines:
        if line.kind not in kinds or line.lane not in frame.lanes:
            continue
        first = ids.index(line.lane)
        last = first
        while last + 1 < len(ids) and ids[last + 1] == line.lane:
            last += 1
        if line.yield_links is not None and (last + 1 >= len(ids) or ids[last + 1] not in line.yield_links):
            continue  # ego takes a link of this lane that has priority (e.g. straight on past a left turn)
        lo, hi = max(first - 1, 0), min(last + 1, len(ids) - 1)
        pose = np.array([[line.pose.x - frame.origin[0], line.pose.y - frame.origin[1]]])
        s_stop = float(frame.s[lo] + geometry.project(pose, frame.xy[lo : hi + 1]).arc_length[0])
        junction_end = s_stop
        j = int(np.searchsorted(frame.s, s_stop, side="right"))
        while j < len(ids) and ids[j] in lanes and lanes[ids[j]].is_junction:
            junction_end = float(frame.s[j])
            j += 1
        s_end = s_stop + max(params.conflict_zone_length, junction_end - s_stop)
        distance = s_stop - s_ego - front
        if distance > params.planning_horizon or s_ego > s_end:
            continue
        if best is None or s_stop < best.s_stop:
            before = frozenset(ids[i] for i in range(len(ids)) if frame.s[i] <= s_stop)
            best = Area(
                stop_line=line,
                s_stop=s_stop,
                s_end=s_end,
                distance=distance,
                lanes_before=before | {line.lane},
            )
    return best
