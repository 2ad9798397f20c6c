"""The functional core of the yield decider, vectorised with numpy.

``decide(inputs, state, params, now) -> (YieldDecision, DeciderState)`` is pure: no Zenoh,
no clock. Filter 1 (route followers, paper eq. 1-2) runs for all agents at once; filter 2
(behavioural intersects) and the collision check (eq. 4-5) run over the flat array of
every densified point of every mode against every route waypoint of the window.
"""

import itertools
from collections.abc import Sequence

import numpy as np
from giveway.schemas.v1 import PredictedObject, YieldDecision
from giveway.services.yield_decider.decision import (
    Area,
    DeciderInputs,
    DeciderState,
    EgoView,
    FollowerResult,
    Path,
    PathResult,
    RouteFrame,
    decide_with,
)
from giveway.services.yield_decider.params import DeciderParams

from giveway.geometry import wrap_angle

__all__ = ["DeciderInputs", "DeciderState", "decide", "check_paths", "route_followers"]


def decide(
    inputs: DeciderInputs, state: DeciderState, params: DeciderParams, now: float
) -> tuple[YieldDecision, DeciderState]:
    return decide_with(route_followers, check_paths, inputs, state, params, now)


def _sq_dist(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Squared distances between every point of ``p`` (P, 2) and of ``w`` (N, 2)."""
    dx = np.subtract.outer(p[:, 0], w[:, 0])
    dx *= dx
    dy = np.subtract.outer(p[:, 1], w[:, 1])
    dy *= dy
    dx += dy
    return dx


def route_followers(
    frame: RouteFrame, objects: Sequence[PredictedObject], params: DeciderParams
) -> list[FollowerResult]:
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
    i0 = np.minimum(np.argmin(_sq_dist(xy, frame.xy), axis=1), n - 2)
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
        np.abs(dth) < params.max_yaw_deviation_rad
    )
    if params.follower_lane_check:
        on_route = np.array(
            [not o.lane_ids or any(lane in frame.lanes for lane in o.lane_ids) for o in objects]
        )
        follower &= on_route
    seg = p1 - p0
    u = seg / np.hypot(seg[:, 0], seg[:, 1])[:, None]
    s_along = frame.s[i0] + ((xy - p0) * u).sum(1)
    return [
        FollowerResult(bool(f), float(bb) if np.isfinite(bb) else None, float(d), float(sa))
        for f, bb, d, sa in zip(follower, b, dth, s_along, strict=True)
    ]


def _densify(pts: np.ndarray, run: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Insert points so consecutive points of a run are at most ``spacing`` apart.
    Returns the points and, for each, the index of the raw point it starts from."""
    same = run[1:] == run[:-1]
    a = np.nonzero(same)[0]
    seg = pts[a + 1, 1:3] - pts[a, 1:3]
    n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / spacing)).astype(np.int64)
    start = np.repeat(a, n)
    offset = np.arange(len(start)) - np.repeat(np.cumsum(n) - n, n)
    frac = offset / np.repeat(n, n)
    mid = pts[start].copy()
    mid[:, :3] += frac[:, None] * (pts[start + 1, :3] - pts[start, :3])
    last = np.nonzero(np.concatenate((~same, [True])))[0]
    key = np.concatenate((start + frac * 0.5, last.astype(float)))
    order = np.argsort(key, kind="stable")
    return np.concatenate((mid, pts[last]))[order], np.concatenate((start, last))[order]


_NONE, _BEFORE, _VOI = (
    PathResult(status="none"),
    PathResult(status="before"),
    PathResult(status="voi"),
)


def _pairs_within(p: np.ndarray, w: np.ndarray, radius: np.ndarray, chunk: int = 8):
    """Pairs (point, waypoint) closer than the point's ``radius``, with their squared distance,
    ordered by point then waypoint. Waypoints are grouped in chunks of consecutive ones:
    a waypoint within r of a point has its chunk's centre within r + the chunk's radius,
    so exact distances are computed only for the few chunks near each point."""
    nw = len(w)
    c_start = np.arange(0, nw, chunk)
    c_size = np.minimum(chunk, nw - c_start)
    centre = w[c_start + c_size // 2]
    c_of = np.arange(nw) // chunk
    c_rad = np.zeros(len(c_start))
    np.maximum.at(c_rad, c_of, np.hypot(*(w - centre[c_of]).T))
    pi, ci = np.nonzero(_sq_dist(p, centre) < (radius[:, None] + c_rad[None, :]) ** 2)
    cnt = c_size[ci]
    pp = np.repeat(pi, cnt)
    ww = np.repeat(c_start[ci], cnt) + (
        np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    )
    dx = p[pp, 0] - w[ww, 0]
    dy = p[pp, 1] - w[ww, 1]
    d2 = dx * dx + dy * dy
    keep = np.nonzero(d2 < radius[pp] ** 2)[0]
    return pp[keep], ww[keep], d2[keep]


def check_paths(
    frame: RouteFrame, ego: EgoView, area: Area, paths: Sequence[Path], params: DeciderParams
) -> list[PathResult]:
    if not paths:
        return []
    lens = np.array([len(p.points) for p in paths])
    total = int(lens.sum())
    flat = itertools.chain.from_iterable(itertools.chain.from_iterable(p.points for p in paths))
    raw = np.fromiter(flat, dtype=float, count=total * 5).reshape(total, 5)  # t, x, y, yaw, v
    raw[:, 1] -= frame.origin[0]
    raw[:, 2] -= frame.origin[1]
    raw_pid = np.repeat(np.arange(len(paths)), lens)

    c0 = int(np.searchsorted(frame.s, ego.s - params.rear_distance, side="left"))
    c1 = int(np.searchsorted(frame.s, area.s_end, side="right"))
    c1 = max(c1, c0 + 1)
    w, s_w, yaw_w = frame.xy[c0:c1], frame.s[c0:c1], frame.yaw[c0:c1]
    half_l = ego.length / 2.0 + params.longitudinal_safety
    half_w = ego.width / 2.0 + params.lateral_safety
    dims_all = np.array([(p.length, p.width) for p in paths])
    reach_all = np.hypot(half_l, half_w) + 0.5 * np.hypot(dims_all[:, 0], dims_all[:, 1])

    # Only points near the window's bounding box can meet the route or touch ego's box.
    # A raw segment with any such point has both ends within one segment length of the
    # box, so far segments are dropped before densifying; a run is a stretch of kept points.
    margin = max(params.intersect_distance, float(reach_all.max()))
    lo, hi = w.min(0) - margin, w.max(0) + margin
    same_path = raw_pid[1:] == raw_pid[:-1]
    seg_len = np.hypot(*np.diff(raw[:, 1:3], axis=0).T)
    grow = float(seg_len[same_path].max()) if same_path.any() else 0.0
    keep = np.all((raw[:, 1:3] >= lo - grow) & (raw[:, 1:3] <= hi + grow), axis=1)
    boundary = np.concatenate(([True], ~same_path | ~keep[:-1]))
    run = np.cumsum(boundary)[keep]
    kept = np.nonzero(keep)[0]
    results = [_NONE] * len(paths)
    if len(kept) == 0:
        return results
    pts, src = _densify(raw[kept], run, params.path_spacing)
    pid = raw_pid[kept][src]
    near = np.nonzero(np.all((pts[:, 1:3] >= lo) & (pts[:, 1:3] <= hi), axis=1))[0]
    if len(near) == 0:
        return results
    pts, pid = pts[near], pid[near]
    reach = reach_all[pid]
    pp, ww, d2 = _pairs_within(pts[:, 1:3], w, np.maximum(reach, params.intersect_distance))

    # filter 2: where each mode first meets the route (points stay in path order); the
    # nearest waypoint of a point that meets the route lies within intersect_distance
    m = np.nonzero(d2 < params.intersect_distance**2)[0]
    first = np.full(len(paths), len(pts))
    np.minimum.at(first, pid[pp[m]], pp[m])
    has_meet = first < len(pts)
    at_first = m[pp[m] == first[pid[pp[m]]]]
    srt = at_first[np.lexsort((ww[at_first], d2[at_first], pid[pp[at_first]]))]
    lead = srt[np.concatenate(([True], pid[pp[srt[1:]]] != pid[pp[srt[:-1]]]))] if len(srt) else srt
    s_meet = np.full(len(paths), np.inf)
    s_meet[pid[pp[lead]]] = s_w[ww[lead]]
    joins = np.array([p.joins_before for p in paths])
    before = has_meet & (s_meet < area.s_stop - params.stop_line_tolerance) & joins
    voi = has_meet & ~before
    results = [
        _VOI if v else (_BEFORE if bf else _NONE)
        for v, bf in zip(voi.tolist(), before.tolist(), strict=True)
    ]
    if not voi.any():
        return results

    # collision check (eq. 4-5) over pairs of VOI points and route waypoints ahead of ego
    k0 = int(np.searchsorted(s_w, ego.s, side="left"))
    cand = np.nonzero(voi[pid[pp]] & (ww >= k0) & (d2 < reach[pp] ** 2))[0]
    if len(cand) == 0:
        return results
    q, n = pp[cand], ww[cand]
    dims = dims_all[pid[q]]
    rel = pts[q, 1:3] - w[n]
    cy, sy = np.cos(yaw_w[n]), np.sin(yaw_w[n])
    lon = rel[:, 0] * cy + rel[:, 1] * sy
    lat = -rel[:, 0] * sy + rel[:, 1] * cy
    phi = pts[q, 3] - yaw_w[n]
    cp, sp = np.abs(np.cos(phi)), np.abs(np.sin(phi))
    al, aw = dims[:, 0] / 2.0, dims[:, 1] / 2.0
    lon_gap = np.abs(lon) - (half_l + cp * al + sp * aw)
    lat_gap = np.abs(lat) - (half_w + sp * al + cp * aw)
    in_box = (lon_gap < 0.0) & (lat_gap < 0.0)
    ttc = np.abs((s_w[n] - ego.s) / ego.speed - pts[q, 0])
    hit = in_box & (ttc < params.time_threshold)
    path_of = pid[q]
    order = np.arange(len(q))
    hit_paths = np.zeros(len(paths), dtype=bool)
    hit_paths[path_of[hit]] = True

    for mask, is_hit in ((hit, True), (in_box & ~hit, False)):
        if not mask.any():
            continue
        sel = np.nonzero(mask)[0]
        if not is_hit:
            # paths that already collide keep their colliding pair
            sel = sel[~hit_paths[path_of[sel]]]
            if len(sel) == 0:
                continue
        srt = sel[np.lexsort((order[sel], ttc[sel], path_of[sel]))]
        grp = path_of[srt]
        lead = srt[np.concatenate(([True], grp[1:] != grp[:-1]))]
        min_s = np.full(len(paths), np.inf)
        np.minimum.at(min_s, path_of[sel], s_w[n[sel]])
        for k in lead:
            p = int(path_of[k])
            results[p] = PathResult(
                status="voi",
                in_box=True,
                collision=is_hit,
                ttc=float(ttc[k]),
                lateral_gap=float(lat_gap[k]),
                longitudinal_gap=float(lon_gap[k]),
                conflict_s=float(min_s[p]),
            )
    return results
