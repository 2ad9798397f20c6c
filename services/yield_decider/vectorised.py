"""The vectorised evaluator of the two checks, with numpy. Filter 1 (route followers, paper
eq. 1-2) runs for all agents at once; filter 2 (behavioural intersects) and the collision
check (eq. 4-5) run over the flat array of every densified point of every mode against
the route waypoints of the window, which are grouped in blocks so that only the pairs of a
point and a nearby block are ever computed.
"""

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from giveway.geometry import wrap_angle
from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider.agent_paths import Path
from giveway.services.yield_decider.area import Area
from giveway.services.yield_decider.evaluator import FollowerResult, PathResult
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame
from giveway.services.yield_decider.timing import EgoView, closing_time


def _sq_dist(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Squared distances between every point ``x, y`` (P,) and every point of ``w`` (N, 2)."""
    dx = np.subtract.outer(x, w[:, 0])
    dx *= dx
    dy = np.subtract.outer(y, w[:, 1])
    dy *= dy
    dx += dy
    return dx


def route_followers(
    frame: RouteFrame, objects: Sequence[PredictedAgent], params: DeciderParams
) -> list[FollowerResult]:
    """Filter 1 for all agents at once: nearest waypoint, intercept and heading difference."""
    if not objects:
        return []
    pose = np.array(
        [
            (o.object.x - frame.origin[0], o.object.y - frame.origin[1], o.object.yaw)
            for o in objects
        ]
    )
    xy, th = pose[:, :2], pose[:, 2]
    n = len(frame.xy)
    i0 = np.minimum(np.argmin(_sq_dist(xy[:, 0], xy[:, 1], frame.xy), axis=1), n - 2)
    p0, p1 = frame.xy[i0], frame.xy[i0 + 1]
    c, s = np.cos(th), np.sin(th)
    d0, d1 = p0 - xy, p1 - xy
    x0, y0 = c * d0[:, 0] + s * d0[:, 1], -s * d0[:, 0] + c * d0[:, 1]
    x1, y1 = c * d1[:, 0] + s * d1[:, 1], -s * d1[:, 0] + c * d1[:, 1]
    dx = x1 - x0
    ok = np.abs(dx) > 1e-9
    safe_dx = np.where(ok, dx, 1.0)
    b = np.where(ok, y0 - (y1 - y0) / safe_dx * x0, np.inf)
    dth = wrap_angle(frame.yaw[i0] - th)
    follower = (np.abs(b) < params.lane_assignment_threshold) & (
        np.abs(dth) < params.max_yaw_deviation
    )
    if params.follower_lane_check:
        on_route = np.array(
            [not o.lane_ids or not frame.lanes.isdisjoint(o.lane_ids) for o in objects]
        )
        follower &= on_route
    seg = p1 - p0
    u = seg / np.hypot(seg[:, 0], seg[:, 1])[:, None]
    s_along = frame.s[i0] + ((xy - p0) * u).sum(1)
    return [
        FollowerResult(f, bb if math.isfinite(bb) else None, d, sa)
        for f, bb, d, sa in zip(
            follower.tolist(), b.tolist(), dth.tolist(), s_along.tolist(), strict=True
        )
    ]


def _densify(pts: np.ndarray, run: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Insert points into rows (t, x, y, yaw) so consecutive points of a run are at most
    ``spacing`` apart. Returns the points and, for each, the raw point it starts from."""
    same = np.concatenate((run[1:] == run[:-1], [False]))
    nxt = np.arange(pts.shape[1]) + same  # a run's last point interpolates towards itself
    n = np.where(
        same,
        np.maximum(1, np.ceil(np.hypot(pts[1, nxt] - pts[1], pts[2, nxt] - pts[2]) / spacing)),
        1.0,
    )
    count = n.astype(np.int64)
    src = np.repeat(np.arange(pts.shape[1]), count)
    frac = (np.arange(len(src)) - np.repeat(np.cumsum(count) - count, count)) / n[src]
    out = pts[:, src]
    out[:3] += frac * (pts[:3, nxt[src]] - out[:3])
    return out, src


_NONE, _BEFORE, _VOI = (
    PathResult(status="none"),
    PathResult(status="before"),
    PathResult(status="voi"),
)

_CHUNK = 8
_FAR = 1e9  # [m] where padding waypoints sit: no agent point is ever near them


class _Chunks:
    """Waypoints in fixed blocks of ``_CHUNK`` consecutive ones (the last padded far away),
    each with a centre and a radius: a waypoint within r of a point has its block's centre
    within r + the block's radius, so exact distances are computed only for the few blocks
    near each point, block by block as dense (blocks, _CHUNK) arrays."""

    def __init__(self, w: np.ndarray, yaw: np.ndarray) -> None:
        nw = len(w)
        nc = -(-nw // _CHUNK)
        pad = nc * _CHUNK - nw
        self.x = np.concatenate((w[:, 0], np.full(pad, _FAR))).reshape(nc, _CHUNK)
        self.y = np.concatenate((w[:, 1], np.full(pad, _FAR))).reshape(nc, _CHUNK)
        self.cos = np.concatenate((np.cos(yaw), np.zeros(pad)))
        self.sin = np.concatenate((np.sin(yaw), np.zeros(pad)))
        self.centre = w[np.minimum(np.arange(nc) * _CHUNK + _CHUNK // 2, nw - 1)]
        c_of = np.arange(nw) // _CHUNK
        self.radius = np.zeros(nc)
        np.maximum.at(self.radius, c_of, np.hypot(*(w - self.centre[c_of]).T))

    def from_index(self, k0: int) -> tuple[np.ndarray, np.ndarray]:
        """The blocks' coordinates with the waypoints before ``k0`` moved far away."""
        x, y = self.x.copy(), self.y.copy()
        x.ravel()[:k0] = _FAR
        y.ravel()[:k0] = _FAR
        return x, y


def _firsts(a: np.ndarray) -> np.ndarray:
    """Where each run of equal values of ``a`` starts (none for an empty ``a``)."""
    return np.nonzero(np.concatenate(([len(a) > 0], a[1:] != a[:-1])))[0]


def _flatten(paths: Sequence[Path], origin: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Every point of every path relative to ``origin`` as rows (t, x, y, yaw), and its path;
    each path's (n, 5) points together and in order. Speed is dropped: nothing below uses it."""
    lens = [len(p.points) for p in paths]
    raw = np.concatenate([p.points for p in paths])[:, :4].T.copy()
    raw[1] -= origin[0]
    raw[2] -= origin[1]
    return raw, np.repeat(np.arange(len(paths), dtype=np.int64), lens)


class _Window(NamedTuple):
    """The route waypoints the paths are checked against (from ``rear_distance`` behind ego
    to the end of the conflict zone), ego's safety box, and the paths' sizes."""

    c0: int  # first route waypoint of the window
    c1: int  # one past its last
    w: np.ndarray  # (N, 2) [m] the window's waypoints
    s_w: np.ndarray  # (N,) [m] their arc lengths
    yaw_w: np.ndarray  # (N,) [rad] their headings
    half_l: float  # [m] half ego's safety box, along
    half_w: float  # [m] half ego's safety box, across
    joins: np.ndarray  # (paths,) each path's ``joins_before``
    speed: np.ndarray  # (paths,) [m/s] each path's speed where it starts
    reach: np.ndarray  # (paths,) [m] centre distance beyond which a pair cannot touch
    half_length: np.ndarray  # (paths,) [m] half the agent's length
    half_width: np.ndarray  # (paths,) [m] half the agent's width


class _Points(NamedTuple):
    """The densified points near the window: time, position, heading, and their path."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    pid: np.ndarray


class _BoxPairs(NamedTuple):
    """Pairs of a point and a waypoint ahead of ego where the agent is inside ego's box."""

    q: np.ndarray  # the pair's point
    n: np.ndarray  # the pair's waypoint within the window
    cos_d: np.ndarray  # cos of (agent yaw - waypoint yaw)
    lon_gap: np.ndarray  # [m] negative inside the box
    lat_gap: np.ndarray  # [m] negative inside the box
    path_of: np.ndarray  # the pair's path


def check_paths(
    frame: RouteFrame, ego: EgoView, area: Area, paths: Sequence[Path], params: DeciderParams
) -> list[PathResult]:
    """Filter 2 and the collision check for every path: where it first meets ego's route,
    and, for a path meeting it at or after the line, its pair of least TTC in ego's box."""
    if not paths:
        return []
    win = _window(frame, ego=ego, area=area, paths=paths, params=params)
    results = [_NONE] * len(paths)
    points = _near_points(paths, frame.origin, win, params)
    if points is None:
        return results
    chunks = _Chunks(win.w, win.yaw_w)
    centre_d2 = _sq_dist(points.x, points.y, chunks.centre)
    voi, results = _filter2(
        points=points, chunks=chunks, centre_d2=centre_d2, win=win, n_paths=len(paths), area=area, params=params
    )
    if not voi.any():
        return results
    # collision check (eq. 4-5) over pairs of VOI points and route waypoints ahead of ego
    k0 = int(np.searchsorted(win.s_w, ego.s, side="left"))
    if k0 >= len(win.w):
        return results
    pairs = _pairs_in_box(points=points, voi=voi, chunks=chunks, centre_d2=centre_d2, win=win, k0=k0)
    if pairs is None:
        return results
    _collisions(pairs=pairs, t=points.t, win=win, ego=ego, results=results, params=params)
    return results


def _window(
    frame: RouteFrame, *, ego: EgoView, area: Area, paths: Sequence[Path], params: DeciderParams
) -> _Window:
    """The window's waypoints, ego's safety box and the paths' sizes as arrays."""
    c0 = int(np.searchsorted(frame.s, ego.s - params.rear_distance, side="left"))
    c1 = int(np.searchsorted(frame.s, area.s_end, side="right"))
    c1 = max(c1, c0 + 1)
    half_l = ego.length / 2.0 + params.longitudinal_safety
    half_w = ego.width / 2.0 + params.lateral_safety
    _, _, _, joins, length, width, speed, _ = zip(*paths, strict=True)
    joins, length, width, speed = np.array(joins), np.array(length), np.array(width), np.array(speed)
    reach_all = np.hypot(half_l, half_w) + 0.5 * np.hypot(length, width)
    return _Window(
        c0=c0,
        c1=c1,
        w=frame.xy[c0:c1],
        s_w=frame.s[c0:c1],
        yaw_w=frame.yaw[c0:c1],
        half_l=half_l,
        half_w=half_w,
        joins=joins,
        speed=speed,
        reach=reach_all,
        half_length=length / 2.0,
        half_width=width / 2.0,
    )


def _near_points(
    paths: Sequence[Path], origin: tuple[float, float], win: _Window, params: DeciderParams
) -> _Points | None:
    """The paths densified to ``path_spacing``, only where near the window's bounding box
    (None when no point is)."""
    raw, raw_pid = _flatten(paths, origin)
    # Only points near the window's bounding box can meet the route or touch ego's box.
    # A raw segment with any such point has both ends within one segment length of the
    # box, so far segments are dropped before densifying; a run is a stretch of kept points.
    margin = max(params.intersect_distance, float(win.reach.max()))
    (x_lo, y_lo), (x_hi, y_hi) = win.w.min(0) - margin, win.w.max(0) + margin
    same_path = raw_pid[1:] == raw_pid[:-1]
    seg_len = np.hypot(np.diff(raw[1]), np.diff(raw[2]))
    grow = float(seg_len[same_path].max()) if same_path.any() else 0.0
    x, y = raw[1], raw[2]
    keep = (x >= x_lo - grow) & (x <= x_hi + grow) & (y >= y_lo - grow) & (y <= y_hi + grow)
    boundary = np.concatenate(([True], ~same_path | ~keep[:-1]))
    run = np.cumsum(boundary)[keep]
    kept = np.nonzero(keep)[0]
    if len(kept) == 0:
        return None
    pts, src = _densify(raw[:, kept], run, params.path_spacing)
    pid = raw_pid[kept][src]
    x, y = pts[1], pts[2]
    near = np.nonzero((x >= x_lo) & (x <= x_hi) & (y >= y_lo) & (y <= y_hi))[0]
    if len(near) == 0:
        return None
    pts, pid = pts[:, near], pid[near]
    pt, px, py, pyaw = pts
    return _Points(t=pt, x=px, y=py, yaw=pyaw, pid=pid)


def _filter2(
    *,
    points: _Points,
    chunks: "_Chunks",
    centre_d2: np.ndarray,
    win: _Window,
    n_paths: int,
    area: Area,
    params: DeciderParams,
) -> tuple[np.ndarray, list[PathResult]]:
    """Filter 2: the first point of each mode with a waypoint within intersect_distance,
    and there the nearest waypoint (the first of equally near ones); which modes meet the
    route at or after the line (VOI), and each mode's status. Points, and so the pairs
    below, are in path order with each path's points together."""
    px, py, pid = points.x, points.y, points.pid
    pi, ci = np.nonzero(centre_d2 < (params.intersect_distance + chunks.radius) ** 2)
    dx = px[pi, None] - chunks.x[ci]
    dy = py[pi, None] - chunks.y[ci]
    meets = pi[((dx * dx + dy * dy) < params.intersect_distance**2).any(axis=1)]
    fp = meets[_firsts(pid[meets])]
    met = pid[fp]
    nearest = np.argmin(_sq_dist(px[fp], py[fp], win.w), axis=1)
    has_meet = np.zeros(n_paths, dtype=bool)
    has_meet[met] = True
    s_meet = np.full(n_paths, np.inf)
    s_meet[met] = win.s_w[nearest]
    before = has_meet & (s_meet < area.s_stop - params.stop_line_tolerance) & win.joins
    voi = has_meet & ~before
    results = [
        _VOI if v else (_BEFORE if bf else _NONE)
        for v, bf in zip(voi.tolist(), before.tolist(), strict=True)
    ]
    return voi, results


def _pairs_in_box(
    *,
    points: _Points,
    voi: np.ndarray,
    chunks: "_Chunks",
    centre_d2: np.ndarray,
    win: _Window,
    k0: int,
) -> _BoxPairs | None:
    """The pairs of a VOI point and a waypoint at or after ``k0`` (ego) within reach, in the
    order point, then waypoint, that fall inside ego's safety box grown by the agent's
    extent along ego's axes (None when there are none)."""
    px, py, pid = points.x, points.y, points.pid
    vp = np.nonzero(voi[pid])[0]
    reach = win.reach[pid[vp]]
    bx, by = chunks.from_index(k0)
    c_live = k0 // _CHUNK  # the first block with a waypoint ahead of ego
    pi, ci = np.nonzero(
        centre_d2[vp, c_live:] < (reach[:, None] + chunks.radius[None, c_live:]) ** 2
    )
    ci += c_live
    dx = px[vp[pi], None] - bx[ci]
    dy = py[vp[pi], None] - by[ci]
    row, col = np.nonzero(dx * dx + dy * dy < (reach[pi] ** 2)[:, None])
    # pairs within reach, in the order point, then waypoint
    flat = row * _CHUNK + col
    dx, dy = dx.ravel()[flat], dy.ravel()[flat]
    q = vp[pi[row]]
    n = ci[row] * _CHUNK + col
    cw, sw = chunks.cos[n], chunks.sin[n]
    lon = dx * cw + dy * sw
    lat = dy * cw - dx * sw
    # cos and sin of (agent yaw - waypoint yaw) by the difference formulas: two trig calls
    # per point instead of two per pair (the reference's cos(yaw - yaw_k), up to rounding)
    cq, sq = np.cos(points.yaw), np.sin(points.yaw)
    cq, sq = cq[q], sq[q]
    cos_d = cq * cw + sq * sw
    cp = np.abs(cos_d)
    sp = np.abs(sq * cw - cq * sw)
    path_of = pid[q]
    al, aw = win.half_length[path_of], win.half_width[path_of]
    lon_gap = np.abs(lon) - (win.half_l + cp * al + sp * aw)
    lat_gap = np.abs(lat) - (win.half_w + sp * al + cp * aw)
    box = np.nonzero((lon_gap < 0.0) & (lat_gap < 0.0))[0]
    if len(box) == 0:
        return None
    return _BoxPairs(
        q=q[box], n=n[box], cos_d=cos_d[box], lon_gap=lon_gap[box], lat_gap=lat_gap[box], path_of=path_of[box]
    )


def _collisions(
    *,
    pairs: _BoxPairs,
    t: np.ndarray,
    win: _Window,
    ego: EgoView,
    results: list[PathResult],
    params: DeciderParams,
) -> None:
    """The time windows of eq. 5 on the in-box pairs; each mode with an in-box pair gets its
    reported pair's result in ``results``."""
    n, path_of = pairs.n, pairs.path_of
    s_n = win.s_w[n]
    lag = t[pairs.q] - ego.arrival[win.c0 : win.c1][n]  # > 0: the agent gets there after ego
    ttc = np.abs(lag)
    # an agent driving ego's way is followed or follows: a following gap, not a crossing one
    follows = pairs.cos_d > params.follow_heading_cos
    after = np.where(
        follows,
        params.follow_time_threshold + closing_time(win.speed[path_of], ego.speed[win.c0 : win.c1][n], params),
        params.time_threshold,
    )
    before = np.where(follows, params.follow_lead_time_threshold, params.lead_time_threshold)
    hit = (lag < after) & (lag > -before)
    # A mode collides when any of its pairs does; the reported pair is its colliding pair
    # of least TTC, else its in-box pair of least TTC (the first of equal ones). A mode's
    # pairs are consecutive.
    start = _firsts(path_of)
    size = np.diff(np.append(start, len(path_of)))
    hit_any = np.logical_or.reduceat(hit, start)
    kind = np.where(np.repeat(hit_any, size), hit, True)  # pairs of the reported kind
    least = np.minimum.reduceat(np.where(kind, ttc, np.inf), start)
    tied = np.nonzero(kind & (ttc == np.repeat(least, size)))[0]
    lead = tied[_firsts(path_of[tied])]
    # the conflict starts at the least arc length of the pairs of the reported kind
    counted = np.where(kind, s_n, np.inf)
    min_s = np.zeros(len(results))
    min_s[path_of[start]] = np.minimum.reduceat(counted, start)
    boxed = path_of[lead]
    for p, c, tt, lat, lon, cs in zip(
        boxed.tolist(),
        hit_any.tolist(),
        ttc[lead].tolist(),
        pairs.lat_gap[lead].tolist(),
        pairs.lon_gap[lead].tolist(),
        min_s[boxed].tolist(),
        strict=True,
    ):
        results[p] = PathResult("voi", True, c, tt, lat, lon, cs)
