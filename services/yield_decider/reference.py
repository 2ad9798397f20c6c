"""A straightforward pure-Python implementation of the same decision, written the way the
authors' C++ loops (``EvaluateRolloutForPredictiveYielding``): per agent, per mode, per
trajectory point, per route waypoint. It exists to check the vectorised evaluator
(identical decisions on the same inputs) and to measure what the vectorisation buys.
"""

import math
from collections.abc import Sequence

from giveway.schemas.v1 import YieldDecision
from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider.agent_paths import Path, point_list
from giveway.services.yield_decider.area import Area
from giveway.services.yield_decider.core import decide_with
from giveway.services.yield_decider.evaluator import FollowerResult, PathResult
from giveway.services.yield_decider.inputs import DeciderInputs, DeciderState
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame
from giveway.services.yield_decider.timing import EgoView, closing_time

__all__ = ["decide"]


def decide(
    inputs: DeciderInputs, state: DeciderState, params: DeciderParams, now: float
) -> tuple[YieldDecision, DeciderState]:
    return decide_with(inputs, state, params, now, followers_fn=route_followers, paths_fn=check_paths)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def route_followers(
    frame: RouteFrame, objects: Sequence[PredictedAgent], params: DeciderParams
) -> list[FollowerResult]:
    xy = frame.xy.tolist()
    yaw = frame.yaw.tolist()
    s_route = frame.s.tolist()
    out = []
    for obj in objects:
        o = obj.object
        ax, ay, th = o.x - frame.origin[0], o.y - frame.origin[1], o.yaw
        best, i = math.inf, 0
        for n, (wx, wy) in enumerate(xy):
            d = (wx - ax) ** 2 + (wy - ay) ** 2
            if d < best:
                best, i = d, n
        i = min(i, len(xy) - 2)
        c, s = math.cos(th), math.sin(th)
        (px0, py0), (px1, py1) = xy[i], xy[i + 1]
        x0, y0 = c * (px0 - ax) + s * (py0 - ay), -s * (px0 - ax) + c * (py0 - ay)
        x1, y1 = c * (px1 - ax) + s * (py1 - ay), -s * (px1 - ax) + c * (py1 - ay)
        if abs(x1 - x0) > 1e-9:
            m = (y1 - y0) / (x1 - x0)
            b: float | None = y0 - m * x0
        else:
            b = None
        dth = _wrap(yaw[i] - th)
        follower = (
            b is not None
            and abs(b) < params.lane_assignment_threshold
            and abs(dth) < params.max_yaw_deviation
        )
        if (
            params.follower_lane_check
            and obj.lane_ids
            and not any(lane in frame.lanes for lane in obj.lane_ids)
        ):
            follower = False
        seg = math.hypot(px1 - px0, py1 - py0)
        s_along = s_route[i] + ((ax - px0) * (px1 - px0) + (ay - py0) * (py1 - py0)) / seg
        out.append(FollowerResult(follower, b, dth, s_along))
    return out


def _densify(points: list, spacing: float, origin: tuple[float, float]) -> list:
    ox, oy = origin
    points = [(t, x - ox, y - oy, yaw, v) for t, x, y, yaw, v in points]
    out = []
    for k in range(len(points) - 1):
        a, b = points[k], points[k + 1]
        n = max(1, math.ceil(math.hypot(b[1] - a[1], b[2] - a[2]) / spacing))
        for j in range(n):
            f = j / n
            out.append(
                (
                    a[0] + f * (b[0] - a[0]),
                    a[1] + f * (b[1] - a[1]),
                    a[2] + f * (b[2] - a[2]),
                    a[3],
                    a[4],
                )
            )
    out.append(tuple(points[-1]))
    return out


def check_paths(
    frame: RouteFrame, ego: EgoView, area: Area, paths: Sequence[Path], params: DeciderParams
) -> list[PathResult]:
    s_all = frame.s.tolist()
    xy_all = frame.xy.tolist()
    yaw_all = frame.yaw.tolist()
    lo = next((k for k, s in enumerate(s_all) if s >= ego.s - params.rear_distance), len(s_all))
    hi = max(k for k, s in enumerate(s_all) if s <= area.s_end) + 1 if s_all[0] <= area.s_end else 0
    hi = max(hi, lo + 1)
    window = list(range(lo, min(hi, len(s_all))))
    ahead = [k for k in window if s_all[k] >= ego.s]
    arrival = ego.arrival.tolist()
    ego_speed = ego.speed.tolist()
    half_l = ego.length / 2.0 + params.longitudinal_safety
    half_w = ego.width / 2.0 + params.lateral_safety
    results = []
    for path in paths:
        pts = _densify(point_list(path.points), params.path_spacing, frame.origin)
        # filter 2: the first point that meets ego's route
        s_meet = None
        for _t, x, y, _, _ in pts:
            best, nearest = math.inf, window[0]
            for k in window:
                d = (xy_all[k][0] - x) ** 2 + (xy_all[k][1] - y) ** 2
                if d < best:
                    best, nearest = d, k
            if best < params.intersect_distance**2:
                s_meet = s_all[nearest]
                break
        if s_meet is None:
            results.append(PathResult(status="none"))
            continue
        if s_meet < area.s_stop - params.stop_line_tolerance and path.joins_before:
            results.append(PathResult(status="before"))
            continue
        # collision check, eq. (4)-(5)
        reach = math.hypot(half_l, half_w) + 0.5 * math.hypot(path.length, path.width)
        al, aw = path.length / 2.0, path.width / 2.0
        hit_best = box_best = None
        hit_s = box_s = math.inf
        for t, x, y, yaw, _ in pts:
            for k in ahead:
                wx, wy = xy_all[k]
                if (wx - x) ** 2 + (wy - y) ** 2 >= reach * reach:
                    continue
                cy, sy = math.cos(yaw_all[k]), math.sin(yaw_all[k])
                lon = (x - wx) * cy + (y - wy) * sy
                lat = -(x - wx) * sy + (y - wy) * cy
                cos_d = math.cos(yaw - yaw_all[k])
                cp, sp = abs(cos_d), abs(math.sin(yaw - yaw_all[k]))
                lon_gap = abs(lon) - (half_l + cp * al + sp * aw)
                lat_gap = abs(lat) - (half_w + sp * al + cp * aw)
                if not (lon_gap < 0.0 and lat_gap < 0.0):
                    continue
                lag = t - arrival[k]  # > 0: the agent gets there after ego
                ttc = abs(lag)
                if cos_d > params.follow_heading_cos:
                    before = params.follow_lead_time_threshold
                    after = params.follow_time_threshold + float(closing_time(path.speed, ego_speed[k], params))
                else:
                    after, before = params.time_threshold, params.lead_time_threshold
                if -before < lag < after:
                    hit_s = min(hit_s, s_all[k])
                    if hit_best is None or ttc < hit_best[0]:
                        hit_best = (ttc, lat_gap, lon_gap)
                else:
                    box_s = min(box_s, s_all[k])
                    if box_best is None or ttc < box_best[0]:
                        box_best = (ttc, lat_gap, lon_gap)
        if hit_best is not None:
            results.append(PathResult("voi", True, True, *hit_best, conflict_s=hit_s))
        elif box_best is not None:
            results.append(PathResult("voi", True, False, *box_best, conflict_s=box_s))
        else:
            results.append(PathResult(status="voi"))
    return results
