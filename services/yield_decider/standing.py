"""Slow agents that stand for a reason and keep their own (standing) prediction instead of
the slow-agent re-prediction: those waiting at a give-way line of their own (unless queued
behind a slow agent already past its line), and those blocked by ego or by a car standing
for ego. Each test is on the agent's corridor: its width plus a margin, along its
likeliest mode's lanes."""

import math
from collections.abc import Sequence

import numpy as np

from giveway.schemas.v1 import EgoState, StopLine
from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider.map_index import MapIndex
from giveway.services.yield_decider.params import DeciderParams


def waiting_at_own_line(
    obj: PredictedAgent,
    give_way_lanes: dict[str, StopLine],
    over_ego: frozenset[str] | None,
    params: DeciderParams,
) -> bool:
    """A slow agent near a give-way line of its own keeps waiting there, unless ego's line
    gives way to that lane: then the agent goes as soon as its own priority traffic has
    passed, ego or no ego: a main-road car waiting in the crossroads for oncoming traffic
    before its left turn, taken to stay, takes its gap as ego crosses in front of it."""
    if params.slow_agent_stop_line_distance <= 0.0:
        return False
    o = obj.object
    for lane in obj.lane_ids:
        line = give_way_lanes.get(lane)
        if (
            line is not None
            and (over_ego is None or line.lane not in over_ego)
            and math.hypot(line.pose.x - o.x, line.pose.y - o.y)
            < params.slow_agent_stop_line_distance
        ):
            return True
    return False


def queued_at_own_line(
    *,
    objects: Sequence[PredictedAgent],
    slow: Sequence[bool],
    waiting: Sequence[bool],
    index: MapIndex,
    params: DeciderParams,
) -> list[bool]:
    """Agents at a give-way line of their own that stand for a slow agent past its line in
    their corridor (within ``blocked_distance``): they go as soon as it goes, whatever the
    line says. An oncoming car going straight stands at its lane's line (there for the left
    turn) behind a left-turner waiting in the junction; kept standing, it is no conflict,
    ego goes as the left-turner goes, and the straight car, right behind it, meets ego.
    A car queued behind one waiting at the same line keeps its
    exemption: it cannot move before that one."""
    out = [False] * len(objects)
    ahead = [j for j, s in enumerate(slow) if s and not waiting[j]]
    if not ahead:
        return out
    boxes = {}
    for j in ahead:
        o = objects[j].object
        boxes[j] = _box_points(o.x, o.y, o.yaw, o.length, o.width)
    for i in (i for i, w in enumerate(waiting) if w):
        centre = _corridor(objects[i], index, params)
        width = objects[i].object.width
        out[i] = any(j != i and _in_corridor(boxes[j], centre, width, params) for j in ahead)
    return out


def _in_corridor(pts: np.ndarray, centre: np.ndarray, width: float, params: DeciderParams) -> bool:
    """Whether any of the points ``pts`` (k, 2) lies within an agent's corridor: its centre
    points ``centre`` and its ``width`` plus ``blocked_lateral_margin`` to each side."""
    reach = width / 2.0 + params.blocked_lateral_margin
    gap = np.hypot(pts[:, None, 0] - centre[None, :, 0], pts[:, None, 1] - centre[None, :, 1])
    return bool(np.any(gap.min(axis=1) < reach))


def _box_points(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """Centre, corners and edge midpoints of a box, (9, 2)."""
    c, s = math.cos(yaw), math.sin(yaw)
    f = np.array([-0.5, 0.0, 0.5])[:, None] * length
    lat = np.array([-0.5, 0.0, 0.5])[None, :] * width
    fx, lx = np.broadcast_arrays(f, lat)
    return np.stack((x + fx.ravel() * c - lx.ravel() * s, y + fx.ravel() * s + lx.ravel() * c), 1)


def blocked_by_ego(
    *,
    objects: Sequence[PredictedAgent],
    slow: Sequence[bool],
    ego: EgoState,
    index: MapIndex,
    params: DeciderParams,
) -> list[int]:
    """Slow agents that stand because ego, or a vehicle standing for ego, is in their way:
    ego's body, or the one of such an agent, lies in the agent's corridor (its width plus
    ``blocked_lateral_margin`` to each side) less than ``blocked_distance`` ahead of its
    front. Re-predicting them at lane speed would drive them through ego, and ego, waiting
    for them, would wait for ever; they keep their own (stopped) prediction.

    The corridor follows the lanes of the agent's likeliest mode: a car waiting inside the
    junction to turn has its nose pointing at ego's stop line, but its way bends off before
    it; a straight corridor along its heading would take it for blocked, and ego would go
    while it goes too. Agents with no lanes get the straight corridor."""
    if params.blocked_distance <= 0.0:
        return []
    cand = [i for i, k in enumerate(slow) if k]
    if not cand:
        return []
    corridors = {i: _corridor(objects[i], index, params) for i in cand}
    d = ego.dimensions
    boxes = [_box_points(ego.pose.x, ego.pose.y, ego.pose.yaw, d.length, d.width)]
    blocked: list[int] = []
    grew = True
    while grew and cand:
        grew = False
        pts = np.concatenate(boxes)
        for i in list(cand):
            o = objects[i].object
            if _in_corridor(pts, corridors[i], o.width, params):
                blocked.append(i)
                cand.remove(i)
                boxes.append(_box_points(o.x, o.y, o.yaw, o.length, o.width))
                grew = True
    return blocked


CORRIDOR_STEP = 0.5  # [m] spacing of a corridor's centre points: well under a corridor's half width


def _corridor(obj: PredictedAgent, index: MapIndex, params: DeciderParams) -> np.ndarray:
    """Centre points (k, 2) of the stretch from the agent's front to ``blocked_distance``
    beyond it, along its likeliest mode's lanes (straight ahead when it has none)."""
    o = obj.object
    ahead = np.arange(0.0, params.blocked_distance + 1e-9, CORRIDOR_STEP)[1:] + o.length / 2.0
    modes = [m for m in obj.modes if m.lane_ids]
    line = index.polyline(tuple(max(modes, key=lambda m: m.probability).lane_ids)) if modes else None
    if line is None:
        return np.column_stack((o.x + ahead * math.cos(o.yaw), o.y + ahead * math.sin(o.yaw)))
    x, y, _ = line.along(float(line.arc_length(np.array([o.x]), np.array([o.y]))[0]) + ahead)
    return np.column_stack((x, y))
