"""Ego's route as the decision's frame: resampled to ``route_spacing``, relative to an
origin, each waypoint with its arc length and lane, and where along it each lane begins and
ends; and ego's place along it."""

import math
from dataclasses import dataclass

import numpy as np

from giveway import geometry
from giveway.schemas.v1 import EgoRoute, EgoState
from giveway.services.yield_decider.params import DeciderParams


@dataclass(frozen=True)
class LaneSpan:
    """Where one of the route's lanes lies along it."""

    lane: str
    s_start: float  # [m]
    s_end: float  # [m]


@dataclass(frozen=True)
class RouteFrame:
    """Ego's route resampled to ``route_spacing``, coordinates relative to ``origin``."""

    xy: np.ndarray  # (N, 2) [m]
    yaw: np.ndarray  # (N,) [rad]
    s: np.ndarray  # (N,) [m] along the route
    lane_ids: list[str]
    origin: tuple[float, float]
    lanes: frozenset[str]
    spans: tuple[LaneSpan, ...]  # the route's lanes in order, each however short

    def span_index(self, lane: str) -> int | None:
        """The first span of ``lane`` along the route, None if the route has no such lane."""
        return next((i for i, sp in enumerate(self.spans) if sp.lane == lane), None)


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
    # a resampled point belongs to the raw segment it lies on, and the segment to the lane of its
    # end waypoint: a lane's first waypoint is its predecessor's last one, dropped above as a
    # repeat, so the segment into a lane's second waypoint is the lane's first (a straight lane
    # of two waypoints is that one segment)
    along = np.linspace(0.0, s_raw[-1], len(res))  # each resampled point's place along the raw route
    idx = np.clip(np.searchsorted(s_raw, along, side="right"), 1, len(raw) - 1)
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
        spans=_spans(ids, np.interp(s_raw, along, s)),
    )


def _spans(ids: list[str], s_raw: np.ndarray) -> tuple[LaneSpan, ...]:
    """Each run of one lane along the raw waypoints (``s_raw``: theirs in the frame's arc
    length), from the start of the segment into its first waypoint (the route's start for the
    first lane) to its last waypoint."""
    out: list[LaneSpan] = []
    start = 0
    for k in range(1, len(ids) + 1):
        if k == len(ids) or ids[k] != ids[start]:
            out.append(LaneSpan(lane=ids[start], s_start=float(s_raw[max(start - 1, 0)]), s_end=float(s_raw[k - 1])))
            start = k
    return tuple(out)


def ego_on_route(frame: RouteFrame, ego: EgoState) -> tuple[float, float]:
    """Ego's arc length [m] along the route and its distance [m] from it (nan or inf for a
    pose so far away that the arithmetic overflows)."""
    p = np.array([[ego.pose.x - frame.origin[0], ego.pose.y - frame.origin[1]]])
    if not math.hypot(p[0, 0], p[0, 1]) < 1e12:
        return 0.0, math.inf
    with np.errstate(all="ignore"):
        proj = geometry.project(p, frame.xy)
    return float(proj.arc_length[0]), float(proj.distance[0])
