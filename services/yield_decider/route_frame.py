"""Ego's route as the decision's frame: resampled to ``route_spacing``, relative to an
origin, each waypoint with its arc length and lane; and ego's place along it."""

import math
from dataclasses import dataclass

import numpy as np

from giveway import geometry
from giveway.schemas.v1 import EgoRoute, EgoState
from giveway.services.yield_decider.params import DeciderParams


@dataclass(frozen=True)
class RouteFrame:
    """Ego's route resampled to ``route_spacing``, coordinates relative to ``origin``."""

    xy: np.ndarray  # (N, 2) [m]
    yaw: np.ndarray  # (N,) [rad]
    s: np.ndarray  # (N,) [m] along the route
    lane_ids: list[str]
    origin: tuple[float, float]
    lanes: frozenset[str]


def route_frame(route: EgoRoute, origin: tuple[float, float], params: DeciderParams) -> RouteFrame:
    raw = np.asarray([(x - origin[0], y - origin[1]) for x, y, _ in route.waypoints], dtype=float)
    keep = np.concatenate(([True], np.hypot(*np.diff(raw, axis=0).T) > 1e-9))
    ids = [lane for lane, k in zip(route.lane_ids, keep, strict=True) if k]
    raw = raw[keep]
    if len(raw) < 2:
        raise ValueError("ego's route has fewer than two distinct waypoints")
    res = geometry.resample(raw, params.route_spacing)
    s_raw = geometry.arc_lengths(raw)
    s = geometry.arc_lengths(res[:, :2])
    # a resampled point belongs to the raw segment it lies on; that segment's first waypoint names the lane
    idx = np.clip(np.searchsorted(s_raw, s, side="right") - 1, 0, len(raw) - 1)
    xy, yaw = res[:, :2].copy(), res[:, 2].copy()
    for a in (xy, yaw, s):
        a.flags.writeable = False  # frames are shared across cycles
    return RouteFrame(
        xy=xy,
        yaw=yaw,
        s=s,
        lane_ids=[ids[i] for i in idx],
        origin=origin,
        lanes=frozenset(ids),
    )


def ego_on_route(frame: RouteFrame, ego: EgoState) -> tuple[float, float]:
    """Ego's arc length [m] along the route and its distance [m] from it (nan or inf for a
    pose so far away that the arithmetic overflows)."""
    p = np.array([[ego.pose.x - frame.origin[0], ego.pose.y - frame.origin[1]]])
    if not math.hypot(p[0, 0], p[0, 1]) < 1e12:
        return 0.0, math.inf
    with np.errstate(all="ignore"):
        proj = geometry.project(p, frame.xy)
    return float(proj.arc_length[0]), float(proj.distance[0])
