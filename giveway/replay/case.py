"""One ego track of a recording, made ready to drive: its route on the map, the path along
it, where it starts and ends, the give-way lines it crosses and the lanes with priority.

Pure: numpy and stdlib.
"""

from dataclasses import dataclass

import numpy as np

from giveway.replay import all_way
from giveway.replay.all_way import Approach
from giveway.replay.longitudinal import Centreline
from giveway.replay.params import ReplayParams
from giveway.replay.route_match import match_route
from giveway.replay.route_path import lane_path
from giveway.replay.tracks import Recording, Track
from giveway.schemas.v1 import MapLanes, StopLines

GIVE_WAY = ("yield", "stop", "all_way_stop")


class ReplayError(ValueError):
    """A track that cannot be an ego: why, in one line."""


@dataclass(frozen=True)
class Line:
    id: str
    kind: str
    s: float  # [m] along ego's path


@dataclass(frozen=True)
class EgoCase:
    track: Track
    route: list[str]
    line: Centreline
    s0: float  # [m] the human's first state along the path
    end: float  # [m] the human's last state along the path: "through" is reaching it
    human_time: float  # [s] the human's time from s0 to end
    lines: list[Line]  # give-way lines on the route, in order
    priority: frozenset[str]  # lanes with priority over ego at those lines
    lane_ends: tuple[float, ...]  # [m] along the path where each lane of the route ends
    all_way: tuple[Approach, ...] = ()  # ego's all-way-stop lines on the route
    all_way_others: tuple[Approach, ...] = ()  # the other all-way-stop lines of those junctions

    def lane_at(self, s: float) -> str:
        """The route's lane at ``s`` [m] along the path."""
        k = int(np.searchsorted(np.asarray(self.lane_ends), s))
        return self.route[min(k, len(self.route) - 1)]


def prepare(recording: Recording, ego_id: int, lanes: MapLanes, stops: StopLines, params: ReplayParams) -> EgoCase:
    """The case of track ``ego_id``; a ReplayError when it is not on the map's lanes."""
    if ego_id not in recording.tracks:
        raise ReplayError(f"track {ego_id} is not in {recording.source}")
    track = recording.tracks[ego_id]
    xy = np.stack([track.x, track.y], axis=1)
    match = match_route(
        xy, track.yaw, lanes, max_distance=params.match_distance, max_heading=params.match_heading
    )
    if match is None or len(match.lanes) < 1:
        raise ReplayError(f"track {ego_id} never drives on a lane of map {lanes.map_id}")
    pts, point_lanes = lane_path(lanes, match.lanes)
    if len(pts) < 2:
        raise ReplayError(f"track {ego_id}'s route {match.lanes} has no length")
    line = Centreline(pts)
    on = [line.project(x, y) for x, y in xy]
    near = [k for k, (_, d) in enumerate(on) if d <= params.match_distance]
    first, last = near[0], near[-1]
    lines, priority = _give_way(stops, match.lanes, line)
    own = [s for s in stops.stop_lines if s.kind == all_way.KIND and s.lane in match.lanes]
    # through = the human's last state on the route, or 1 m before the route's end
    end = min(on[last][0], line.length - 1.0)
    s = np.array([p for p, _ in on[first : last + 1]])
    t = track.t[first : last + 1]
    reached = int(np.argmax(s >= end)) if (s >= end).any() else len(s) - 1
    return EgoCase(
        track=track,
        route=match.lanes,
        line=line,
        s0=on[first][0],
        end=end,
        human_time=float(t[reached] - t[0]),
        lines=lines,
        priority=priority,
        all_way=tuple(all_way.Approach.of(s) for s in own),
        all_way_others=all_way.junction(own, stops, params.junction_radius) if own else (),
        lane_ends=tuple(
            float(line.s[max(0, min(len(line.s) - 1, _last(point_lanes, lid)))]) for lid in match.lanes
        ),
    )


def _last(point_lanes: list[str], lane: str) -> int:
    return len(point_lanes) - 1 - point_lanes[::-1].index(lane)


def _give_way(stops: StopLines, route: list[str], line: Centreline) -> tuple[list[Line], frozenset[str]]:
    on_route = [s for s in stops.stop_lines if s.kind in GIVE_WAY and s.lane in route]
    lines = sorted(
        (Line(s.id, s.kind, line.project(s.pose.x, s.pose.y)[0]) for s in on_route), key=lambda ln: ln.s
    )
    priority = frozenset(lane for s in on_route for lane in (s.right_of_way_lanes or ()))
    return lines, priority


def crosses_a_line(case: EgoCase) -> bool:
    """The human drove past a give-way line of its route (the ``--ego auto`` rule)."""
    return any(case.s0 < ln.s < case.end for ln in case.lines)
