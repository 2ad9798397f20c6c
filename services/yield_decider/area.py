"""Yield-area discovery (paper 4.1): the first give-way stop line on ego's route within the
planning horizon whose conflict zone ego has not left, placed along the route."""

from dataclasses import dataclass

import numpy as np

from giveway import geometry
from giveway.schemas.v1 import Lane, StopLine, StopLines
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import LaneSpan, RouteFrame


@dataclass(frozen=True)
class Area:
    """The give-way area: its stop line, where the line and the conflict zone lie along the
    route, and how far ego's front is from the line."""

    stop_line: StopLine
    s_stop: float  # [m] along the route
    s_end: float  # [m] end of the conflict zone along the route
    distance: float  # [m] ego's front bumper to the stop line, negative once past
    lanes_before: frozenset[str]  # route lanes up to the stop line
    # lanes with priority over the link ego takes at the line, where the map says; None: unknown
    priority_lanes: frozenset[str] | None = None


@dataclass(frozen=True)
class LineArea:
    """A give-way stop line on the route and its conflict zone along it: what an Area is
    but for ego's place, the same every cycle of one route and map."""

    stop_line: StopLine
    s_stop: float  # [m] along the route
    s_end: float  # [m] end of the conflict zone along the route
    lanes_before: frozenset[str]  # route lanes up to the stop line
    priority_lanes: frozenset[str] | None = None  # over the link ego takes; None: unknown


def find_area(
    frame: RouteFrame,
    *,
    s_ego: float,
    stop_lines: StopLines,
    lanes: dict[str, Lane],
    params: DeciderParams,
    front: float = 0.0,
    candidates: list[LineArea] | None = None,
) -> Area | None:
    """The first give-way stop line on the route within the horizon whose conflict zone ego's
    centre ``s_ego`` is not past; ``distance`` is from ego's front bumper, ``front`` [m] ahead
    of the centre, to the line. ``candidates``: :func:`line_areas` of the same route, map and
    parameters, where the caller keeps them."""
    if candidates is None:
        candidates = line_areas(frame, stop_lines=stop_lines, lanes=lanes, params=params)
    best: LineArea | None = None
    for c in candidates:
        distance = c.s_stop - s_ego - front
        if distance > params.planning_horizon or s_ego > c.s_end:
            continue
        if best is None or c.s_stop < best.s_stop:
            best = c
    if best is None:
        return None
    return Area(
        stop_line=best.stop_line,
        s_stop=best.s_stop,
        s_end=best.s_end,
        distance=best.s_stop - s_ego - front,
        lanes_before=best.lanes_before,
        priority_lanes=best.priority_lanes,
    )


def line_areas(
    frame: RouteFrame, *, stop_lines: StopLines, lanes: dict[str, Lane], params: DeciderParams
) -> list[LineArea]:
    """Every give-way stop line on the route whose link ego takes, in the stop lines' order,
    with its conflict zone: from the line ``conflict_zone_length`` on, or to the end of the
    junction lanes after it where they are longer."""
    kinds = set(params.yield_kinds)
    spans = frame.spans
    out = []
    for line in stop_lines.stop_lines:
        i = frame.span_index(line.lane) if line.kind in kinds else None
        if i is None:
            continue
        link = spans[i + 1].lane if i + 1 < len(spans) else None
        if line.yield_links is not None and link not in line.yield_links:
            continue  # ego takes a link of this lane that has priority (e.g. straight on past a left turn)
        s_stop = _on_span(frame, spans[i], line)
        junction_end = s_stop
        for after in spans[i + 1 :]:
            if after.lane not in lanes or not lanes[after.lane].is_junction:
                break
            junction_end = after.s_end
        out.append(
            LineArea(
                stop_line=line,
                s_stop=s_stop,
                s_end=s_stop + max(params.conflict_zone_length, junction_end - s_stop),
                lanes_before=frozenset(sp.lane for sp in spans[: i + 1]),
                priority_lanes=priority_over(line, link),
            )
        )
    return out


def _on_span(frame: RouteFrame, span: LaneSpan, line: StopLine) -> float:
    """[m] the line's place along the route, projected onto its lane's stretch of the frame
    (with the waypoint before it and the one after: a lane shorter than the spacing has none)."""
    lo = max(int(np.searchsorted(frame.s, span.s_start, side="right")) - 1, 0)
    hi = min(int(np.searchsorted(frame.s, span.s_end, side="left")), len(frame.s) - 1)
    hi = max(hi, min(lo + 1, len(frame.s) - 1))
    pose = np.array([[line.pose.x - frame.origin[0], line.pose.y - frame.origin[1]]])
    return float(frame.s[lo] + geometry.project(pose, frame.xy[lo : hi + 1]).arc_length[0])


def priority_over(line: StopLine, link: str | None) -> frozenset[str] | None:
    """The lanes with priority over the link into ``link`` (the route's lane after the
    line's): the map's per-link list where it has one for that link, else the line's own
    (every link of the lane together); None where the map states none."""
    by_link = line.right_of_way_by_link
    if by_link is not None and link in by_link:
        return frozenset(by_link[link])
    return None if line.right_of_way_lanes is None else frozenset(line.right_of_way_lanes)
