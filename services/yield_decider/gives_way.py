"""Agents that give way to ego at a line of their own: a mode whose lanes take the agent
through a give-way line where the map gives a lane of ego's way priority over the agent's
link (a car coming to a later entry of the roundabout ego drives round, a left-turner on
the opposite minor road of a crossroads ego crosses straight) stops at that line while the
agent can still stop there braking at most ``stop_expected_deceleration``: its points
from the line on stand at the line. The paper's Figure 4: such a vehicle "should yield for
AV according to the road signs" and is no vehicle to yield to. One too close or too fast
to stop keeps its predicted path."""

import math
from collections.abc import Sequence

import numpy as np

from giveway.schemas.v1 import StopLine, TrackedObject
from giveway.services.yield_decider.area import priority_over
from giveway.services.yield_decider.arrival import front_past
from giveway.services.yield_decider.params import DeciderParams

# all-way stops have their own order (arrival.py); the rule is for yield and stop lines
KINDS = frozenset({"yield", "stop"})


def lines_by_lane(stop_lines: Sequence[StopLine], params: DeciderParams) -> dict[str, StopLine]:
    """The yield and stop lines the decider gives way at (``yield_kinds``), by their lane."""
    kinds = KINDS & set(params.yield_kinds)
    return {line.lane: line for line in stop_lines if line.kind in kinds}


def line_giving_way(
    lane_ids: Sequence[str],
    *,
    lines: dict[str, StopLine],
    ego_lanes: frozenset[str],
    over_ego: frozenset[str] | None,
) -> StopLine | None:
    """The first give-way line along a mode's lanes, where the map has the link the mode
    takes there give way to a lane in ``ego_lanes`` (ego's route from its own lane on);
    None where the mode's first such line does not, or it has none. A mode from a lane
    that has priority over ego's link at ego's line (``over_ego``) never gives way."""
    for k, lane in enumerate(lane_ids[:-1]):
        line = lines.get(lane)
        if line is None:
            continue
        link = lane_ids[k + 1]
        if line.yield_links is not None and link not in line.yield_links:
            continue  # the mode takes a link of this lane that has priority here
        if over_ego is not None and lane in over_ego:
            return None
        priority = priority_over(line, link)
        return line if priority is not None and not priority.isdisjoint(ego_lanes) else None
    return None


def stopping_deceleration(line: StopLine, obj: TrackedObject, params: DeciderParams) -> float:
    """[m/s²] what stopping with its front at ``line`` takes the agent: 0 standing with its
    front at most ``standing_past_line`` past it, inf moving with its front past it. The
    agent can stop there when this is at most ``stop_expected_deceleration``."""
    past = front_past(line, obj.x, obj.y, obj.length)
    speed = abs(obj.v)
    if speed < params.arrival_speed:
        return 0.0 if past <= params.standing_past_line else math.inf
    if past > 0.0:
        return math.inf
    return speed * speed / (2.0 * max(-past, 1e-3))


def held_at_line(
    points: Sequence[Sequence[float]] | np.ndarray, line: StopLine, length: float, params: DeciderParams
) -> np.ndarray:
    """The (n, 5) points with the agent standing at ``line`` from the first point whose
    front would be past it (within ``lane_assignment_threshold`` of the line's pose across
    its lane) on: each later point keeps its time and takes the last position before the
    line at speed 0. Unchanged where no point passes the line."""
    pts = np.asarray(points, dtype=float)
    c, s = math.cos(line.pose.yaw), math.sin(line.pose.yaw)
    dx, dy = pts[:, 1] - line.pose.x, pts[:, 2] - line.pose.y
    past = (dx * c + dy * s + length / 2.0 > 0.0) & (np.abs(dy * c - dx * s) < params.lane_assignment_threshold)
    hits = np.flatnonzero(past)
    if len(hits) == 0:
        return pts
    k = int(hits[0])
    out = pts.copy()
    out[k:, 1:4] = out[max(k - 1, 0), 1:4]
    out[k:, 4] = 0.0
    return out
