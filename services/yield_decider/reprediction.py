"""The slow-agent re-prediction (the authors' rule, paper 4.2.2): agents slower than
``slow_agent_threshold`` are given new paths along their modes' lanes, at least at
``slow_agent_speed`` and pulling away up to the first lane's limit; a ``stop`` mode so up to
the end of its lanes (its line), where it stands."""

import math
from collections.abc import Sequence

import numpy as np

from giveway.schemas.v1 import TrackedObject
from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider.map_index import MapIndex
from giveway.services.yield_decider.params import DeciderParams


def repredicted(
    objects: Sequence[PredictedAgent], slow: Sequence[bool], index: MapIndex, params: DeciderParams
) -> dict[tuple[int, tuple[str, ...], bool], np.ndarray]:
    """The re-predicted (n, 5) points of every mode of every ``slow`` agent, by agent, the
    mode's lane sequence and whether it is a ``stop`` mode; all agents whose modes follow the
    same lanes the same way are done at once."""
    slow_modes: dict[tuple[tuple[str, ...], bool], list[int]] = {}  # (lanes, stops) -> agents
    for i, obj in enumerate(objects):
        if slow[i]:
            for mode in obj.modes:
                agents = slow_modes.setdefault((tuple(mode.lane_ids), mode.kind == "stop"), [])
                if not agents or agents[-1] != i:  # two modes of one agent along the same lanes
                    agents.append(i)
    again: dict[tuple[int, tuple[str, ...], bool], np.ndarray] = {}
    for (lanes, stops), agents in slow_modes.items():
        pts = _along_lanes([objects[i].object for i in agents], lanes, index, params, stops=stops)
        again.update(((i, lanes, stops), p) for i, p in zip(agents, pts, strict=True))
    return again


def _along_lanes(
    objs: Sequence[TrackedObject],
    lane_ids: tuple[str, ...],
    index: MapIndex,
    params: DeciderParams,
    *,
    stops: bool = False,
) -> list[np.ndarray]:
    """The authors' rule for slow agents: drive the mode's lanes at least at a fixed speed,
    so a car standing in the roundabout still reaches ego's conflict zone in the check; and,
    beyond it, pulling away at ``slow_agent_acceleration`` up to the first lane's limit: a car
    entering a ring at 4 m/s reaches 7.4 m/s within seconds, and taken to stay at 5 m/s it
    lets ego merge 11 m ahead of it, where it must brake hard.
    A ``stop`` mode (``stops``) stands once its front reaches the end of its lanes, the line
    it stops at: driven on straight past it, a car queued at a roundabout's entry crossed the
    central island into ego's entry. All agents whose mode follows the same lanes are
    re-predicted at once."""
    first = next((index.lanes[lane] for lane in lane_ids if lane in index.lanes), None)
    limit = first.speed_limit if first is not None else math.inf
    n = int(math.floor(params.reprediction_horizon / params.reprediction_step + 1e-9)) + 1
    times = np.arange(n) * params.reprediction_step
    v0 = np.abs([o.v for o in objs])[:, None]
    # no known limit: no acceleration either (the authors' constant speed)
    accel = params.slow_agent_acceleration if math.isfinite(limit) else 0.0
    dist, speed = pull_away(v0, floor=min(params.slow_agent_speed, limit), accel=accel, limit=limit, t=times)
    polyline = index.polyline(lane_ids)
    if polyline is not None:
        x0, y0 = np.array([o.x for o in objs]), np.array([o.y for o in objs])
        s0 = polyline.arc_length(x0, y0)[:, None]
        s = s0 + dist
        if stops:
            end = np.maximum(polyline.s[-1] - np.array([o.length for o in objs])[:, None] / 2.0, s0)
            speed = np.where(s < end, speed, 0.0)
            s = np.minimum(s, end)
        x, y, yaw = polyline.along(s)
    else:
        heading = np.array([o.yaw for o in objs])[:, None]
        x = np.array([o.x for o in objs])[:, None] + dist * np.cos(heading)
        y = np.array([o.y for o in objs])[:, None] + dist * np.sin(heading)
        yaw = np.broadcast_to(heading, x.shape)
    out = np.empty(x.shape + (5,))
    out[..., 0] = times
    out[..., 1] = x
    out[..., 2] = y
    out[..., 3] = yaw
    out[..., 4] = speed
    return list(out)


def pull_away(
    v0: np.ndarray, *, floor: float, accel: float, limit: float, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance [m] and speed [m/s] at times ``t`` of agents at ``v0`` that go at least at
    ``floor`` and otherwise accelerate at ``accel`` up to ``limit`` (or their own speed, if
    faster): v(t) = max(floor, min(v0 + accel t, max(limit, v0)))."""
    start = np.maximum(v0, floor)
    cap = np.maximum(limit, start)
    if accel <= 0.0:
        return start * t, np.broadcast_to(start, np.broadcast(start, t).shape).copy()
    t_floor = np.maximum(floor - v0, 0.0) / accel  # until the ramp from v0 passes the floor
    t_ramp = (cap - start) / accel  # then from ``start`` up to the cap
    held = np.minimum(t, t_floor)
    r = np.minimum(np.maximum(t - t_floor, 0.0), t_ramp)
    dist = start * held + start * r + 0.5 * accel * r * r + cap * np.maximum(t - t_floor - t_ramp, 0.0)
    return dist, start + accel * r
