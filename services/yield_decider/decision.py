"""What both implementations of the decision share: inputs, state, yield-area discovery,
agent paths, and turning per-agent results into the closed YieldDecision variant.

The two evaluators (``core`` vectorised, ``reference`` per-waypoint loops) differ only in
filter 1 (route followers) and in filter 2 plus the collision check on agent paths; they
plug into :func:`decide_with`.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from giveway import geometry
from giveway.schemas.v1 import (
    AgentVerdict,
    Clear,
    Committed,
    EgoRoute,
    EgoState,
    FailSafe,
    Lane,
    Leader,
    MapLanes,
    NoYieldArea,
    StopLine,
    StopLines,
    TrackedObject,
    Yield,
    YieldDecision,
)
from giveway.schemas.v2 import PredictedObject, PredictedObjects
from giveway.services.yield_decider.params import DeciderParams

# (t [s], x [m], y [m], yaw [rad], v [m/s]) as in schemas.v1.common.TimedPoint
Point = tuple[float, float, float, float, float]


@dataclass(frozen=True)
class DeciderInputs:
    """One cycle's inputs; ``None`` means that input has not arrived (the decision fails safe)."""

    predictions: PredictedObjects
    ego: EgoState | None = None
    route: EgoRoute | None = None
    stop_lines: StopLines | None = None
    lanes: MapLanes | None = None


@dataclass(frozen=True)
class DeciderState:
    """What the decision remembers between cycles (hold-clear hysteresis, pass-judge latch)."""

    stop_line: str | None = None
    last_kind: str | None = None
    last_collision: float | None = None  # pipeline time of the last cycle with a collision
    yield_to: tuple[int, ...] = ()
    committed: bool = False


@dataclass(frozen=True)
class RouteFrame:
    """Ego's route resampled to ``route_spacing``, coordinates relative to ``origin``."""

    xy: np.ndarray  # (N, 2) [m]
    yaw: np.ndarray  # (N,) [rad]
    s: np.ndarray  # (N,) [m] along the route
    lane_ids: list[str]
    origin: tuple[float, float]
    lanes: frozenset[str]


@dataclass(frozen=True)
class Area:
    stop_line: StopLine
    s_stop: float  # [m] along the route
    s_end: float  # [m] end of the conflict zone along the route
    distance: float  # [m] ego's front bumper to the stop line, negative once past
    lanes_before: frozenset[str]  # route lanes up to the stop line


# Path, FollowerResult and PathResult are built per agent or per mode every cycle: named
# tuples, as they construct several times faster than frozen dataclasses.
class Path(NamedTuple):
    """One mode of one agent as timed points in the map frame."""

    agent: int
    mode: int
    points: Sequence[Point] | np.ndarray  # (n, 5) array where re-predicted
    joins_before: (
        bool  # the mode's lanes allow it to join ego's route before the line (or are unknown)
    )
    length: float  # [m] agent length
    width: float  # [m] agent width
    speed: float  # [m/s] the mode's speed where it starts


class FollowerResult(NamedTuple):
    """Filter 1 for one agent (paper eq. 1-2)."""

    follower: bool
    b: float | None  # None when the route runs along the agent's y axis (no intercept)
    dtheta: float
    s_along: float  # [m] the agent's position along the route


class PathResult(NamedTuple):
    """Filter 2 and the collision check for one path."""

    status: str  # "none" (never meets the route), "before" (meets it before the line), "voi"
    in_box: bool = False  # some pair of waypoint and path point fell inside the safety box
    collision: bool = False
    ttc: float | None = None
    lateral_gap: float | None = None
    longitudinal_gap: float | None = None
    conflict_s: float | None = None  # [m] first route arc length of a (colliding, else in-box) pair


@dataclass(frozen=True)
class EgoView:
    s: float  # [m] ego along the route
    arrival: np.ndarray  # [s] when ego would reach each route waypoint going now (inf behind it)
    speed: np.ndarray  # [m/s] ego's speed there (0 behind it)
    length: float
    width: float


def arrival_times(
    frame: RouteFrame, s_ego: float, speed: float, s_end: float, lanes: dict[str, Lane], params: DeciderParams
) -> tuple[np.ndarray, np.ndarray]:
    """Ego's time cost t_n to every route waypoint up to ``s_end`` if it went now, and its
    speed there: from its speed, accelerating at ``ego_acceleration`` up to each lane's
    speed limit (at most ``ego_max_speed``), and braking at ``comfort_deceleration`` ahead
    of a lower limit (a junction's turning lane) so as to be at it there.

    The paper's t_n = D / V holds for an ego at speed; from a stop it would be infinite, and
    any floor speed makes far waypoints too late and near ones too early, so a waiting ego
    misjudges both the gaps it could take and the ones it must not. Kept at its approach
    speed through the turn, ego at 12.5 m/s was due 2.4 s ahead of an oncoming car that it
    then met 1 s ahead of, slowed to the turn's 8 m/s (left_turn episode 1015)."""
    out = np.full(len(frame.s), np.inf)
    speeds = np.zeros(len(frame.s))
    k0 = int(np.searchsorted(frame.s, s_ego, side="left"))
    k1 = int(np.searchsorted(frame.s, s_end, side="right")) + 1
    if k0 >= len(frame.s):
        return out, speeds
    s = frame.s[k0:k1]
    cap = [
        min(lanes[i].speed_limit if i in lanes else params.ego_max_speed, params.ego_max_speed)
        for i in frame.lane_ids[k0:k1]
    ]
    a2, b2 = 2.0 * params.ego_acceleration, 2.0 * params.comfort_deceleration
    # the fastest ego may be at each waypoint and still brake to every lower limit after it
    envelope = list(cap)
    for k in range(len(envelope) - 2, -1, -1):
        envelope[k] = min(envelope[k], math.sqrt(envelope[k + 1] ** 2 + b2 * (s[k + 1] - s[k])))
    t, v, last = 0.0, max(speed, 0.0), s_ego
    times, vs = [], []
    for sk, bound in zip(s.tolist(), envelope, strict=True):
        ds = max(sk - last, 0.0)
        # below the envelope ego accelerates up to it; above it (too fast for a limit ahead,
        # or faster than ego_max_speed) it brakes comfortably
        v_next = min(math.sqrt(v * v + a2 * ds), max(bound, math.sqrt(max(v * v - b2 * ds, 0.0))))
        if ds > 0.0:
            t += 2.0 * ds / max(v + v_next, 1e-6)
        times.append(t)
        vs.append(v_next)
        v, last = v_next, sk
    out[k0:k1] = times
    speeds[k0:k1] = vs
    return out, speeds


def start_delay(state: DeciderState, now: float, params: DeciderParams) -> float:
    """[s] how much later than now a yielding ego can start: a Clear moves it only after the
    FSM's hold, ``ego_start_delay`` after the first Clear. Judged as if ego went at once, the
    gap behind ego shrank by that hold, and ring cars braked hard 10-12 m behind ego after
    it merged (roundabout episodes 1022, 1040 of the closed loop)."""
    if state.last_kind in ("yield", "fail_safe"):
        return params.ego_start_delay
    if state.last_kind == "clear" and state.last_collision is not None:
        # the first Clear came when the decider's own hold ran out
        first_clear = state.last_collision + (params.clear_hold_time if params.hold_enabled else 0.0)
        return min(params.ego_start_delay, max(0.0, params.ego_start_delay - (now - first_clear)))
    return 0.0


_OUT_OF_RANGE = FollowerResult(False, None, math.nan, -math.inf)

FollowerFn = Callable[[RouteFrame, Sequence[PredictedObject], DeciderParams], list[FollowerResult]]
PathFn = Callable[[RouteFrame, EgoView, Area, Sequence[Path], DeciderParams], list[PathResult]]

REQUIRED = ("ego/state", "ego/route", "map/stop_lines", "map/lanes")


def missing_inputs(
    inputs: DeciderInputs, params: DeciderParams, now: float
) -> tuple[list[str], str | None]:
    """Inputs that are absent or stale, and the reason for the fail-safe decision."""
    present = {
        "ego/state": inputs.ego is not None,
        "ego/route": inputs.route is not None,
        "map/stop_lines": inputs.stop_lines is not None,
        "map/lanes": inputs.lanes is not None,
    }
    missing = [name for name in REQUIRED if not present[name]]
    if missing:
        return missing, "missing " + ", ".join(missing)
    assert inputs.ego is not None
    age = now - inputs.ego.stamp
    if abs(age) > params.max_ego_age:
        return [
            "ego/state"
        ], f"ego state is {age:.3f} s from the prediction stamp (limit {params.max_ego_age} s)"
    return [], None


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


_LAST_FRAME: list[tuple[EgoRoute, float, RouteFrame]] = []


def cached_route_frame(route: EgoRoute, params: DeciderParams) -> RouteFrame:
    """The frame of ``route`` relative to its first waypoint, reused while the same route
    message comes in: the route is latched and changes far less often than the cycle runs."""
    if _LAST_FRAME and _LAST_FRAME[0][0] is route and _LAST_FRAME[0][1] == params.route_spacing:
        return _LAST_FRAME[0][2]
    x0, y0, _ = route.waypoints[0]
    frame = route_frame(route, (x0, y0), params)
    _LAST_FRAME[:] = [(route, params.route_spacing, frame)]
    return frame


def ego_on_route(frame: RouteFrame, ego: EgoState) -> tuple[float, float]:
    """Ego's arc length [m] along the route and its distance [m] from it (nan or inf for a
    pose so far away that the arithmetic overflows)."""
    p = np.array([[ego.pose.x - frame.origin[0], ego.pose.y - frame.origin[1]]])
    if not math.hypot(p[0, 0], p[0, 1]) < 1e12:
        return 0.0, math.inf
    with np.errstate(all="ignore"):
        proj = geometry.project(p, frame.xy)
    return float(proj.arc_length[0]), float(proj.distance[0])


def bounded(trajectories: Sequence[np.ndarray], ego: EgoState, params: DeciderParams) -> list[int]:
    """How many leading points of each (n, 5) trajectory the check uses: the path ends before
    its first point further than ``agent_range`` from ego, before a step faster than
    ``max_agent_speed`` (or back in time), and where it grows longer than ``max_path_length``.
    Without this, a valid message with points 1e15 m apart would be densified to one point
    per ``path_spacing``."""
    lens = [len(t) for t in trajectories]
    n = sum(lens)
    if n == 0:
        return lens
    pts = np.concatenate(trajectories)
    starts = np.cumsum(lens) - lens
    with np.errstate(all="ignore"):
        bad = ~(np.hypot(pts[:, 1] - ego.pose.x, pts[:, 2] - ego.pose.y) <= params.agent_range)
        step = np.hypot(np.diff(pts[:, 1]), np.diff(pts[:, 2]))
        dt = np.diff(pts[:, 0])
        fast = ~((dt >= 0.0) & (step <= params.max_agent_speed * dt + 1.0))
        step = np.where(fast, 0.0, step)
        first = np.zeros(n, dtype=bool)
        first[starts[np.array(lens) > 0]] = True
        fast = np.concatenate(([False], fast)) & ~first
        step = np.concatenate(([0.0], step))
        step[first] = 0.0
        travelled = np.cumsum(step)
        travelled -= np.repeat(travelled[starts], lens)
        bad |= fast | ~(travelled <= params.max_path_length)
    out = []
    for k0, m in zip(starts.tolist(), lens, strict=True):
        hits = np.flatnonzero(bad[k0 : k0 + m])
        out.append(int(hits[0]) if len(hits) else m)
    return out


def find_area(
    frame: RouteFrame,
    s_ego: float,
    stop_lines: StopLines,
    lanes: dict[str, Lane],
    params: DeciderParams,
    front: float = 0.0,
) -> Area | None:
    """The first give-way stop line on the route within the horizon whose conflict zone ego's
    centre ``s_ego`` is not past; ``distance`` is from ego's front bumper, ``front`` [m] ahead
    of the centre, to the line."""
    kinds = set(params.yield_kinds)
    best: Area | None = None
    ids = frame.lane_ids
    for line in stop_lines.stop_lines:
        if line.kind not in kinds or line.lane not in frame.lanes:
            continue
        first = ids.index(line.lane)
        last = first
        while last + 1 < len(ids) and ids[last + 1] == line.lane:
            last += 1
        if line.yield_links is not None and (last + 1 >= len(ids) or ids[last + 1] not in line.yield_links):
            continue  # ego takes a link of this lane that has priority (e.g. straight on past a left turn)
        lo, hi = max(first - 1, 0), min(last + 1, len(ids) - 1)
        pose = np.array([[line.pose.x - frame.origin[0], line.pose.y - frame.origin[1]]])
        s_stop = float(frame.s[lo] + geometry.project(pose, frame.xy[lo : hi + 1]).arc_length[0])
        junction_end = s_stop
        j = int(np.searchsorted(frame.s, s_stop, side="right"))
        while j < len(ids) and ids[j] in lanes and lanes[ids[j]].is_junction:
            junction_end = float(frame.s[j])
            j += 1
        s_end = s_stop + max(params.conflict_zone_length, junction_end - s_stop)
        distance = s_stop - s_ego - front
        if distance > params.planning_horizon or s_ego > s_end:
            continue
        if best is None or s_stop < best.s_stop:
            before = frozenset(ids[i] for i in range(len(ids)) if frame.s[i] <= s_stop)
            best = Area(
                stop_line=line,
                s_stop=s_stop,
                s_end=s_end,
                distance=distance,
                lanes_before=before | {line.lane},
            )
    return best


class LanePolyline:
    """Concatenated centrelines of a lane sequence, with what projecting onto it needs."""

    def __init__(self, line: np.ndarray) -> None:
        self.line = line
        self.s = geometry.arc_lengths(line)
        self.ax, self.ay = line[:-1, 0].copy(), line[:-1, 1].copy()
        self.abx, self.aby = np.diff(line[:, 0]), np.diff(line[:, 1])
        self.len2 = np.maximum(self.abx * self.abx + self.aby * self.aby, 1e-12)
        self.seg_len = np.sqrt(self.len2)
        self.seg_yaw = np.arctan2(self.aby, self.abx)

    def along(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x, y [m] and segment yaw [rad] at arc lengths ``s`` (any shape); past the end of
        the line it carries on straight."""
        seg = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.line) - 2)
        yaw = self.seg_yaw[seg]
        over = np.maximum(s - self.s[-1], 0.0)
        x = np.interp(s, self.s, self.line[:, 0]) + over * np.cos(yaw)
        y = np.interp(s, self.s, self.line[:, 1]) + over * np.sin(yaw)
        return x, y, yaw

    def arc_length(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Arc length [m] of the foot points of points ``x, y`` (as ``geometry.project``),
        without rebuilding the segments for every call."""
        dx, dy = x[:, None] - self.ax, y[:, None] - self.ay
        t = np.clip((dx * self.abx + dy * self.aby) / self.len2, 0.0, 1.0)
        dx -= t * self.abx
        dy -= t * self.aby
        seg = np.argmin(dx * dx + dy * dy, axis=1)
        return self.s[seg] + t[np.arange(len(x)), seg] * self.seg_len[seg]


class MapIndex:
    """Lanes by id and the polylines of lane sequences of one MapLanes message. The map is
    latched and immutable, so this is built once per map, not once per cycle."""

    MAX_POLYLINES = 4096

    def __init__(self, msg: MapLanes) -> None:
        self.msg = msg
        self.lanes = {lane.id: lane for lane in msg.lanes}
        self._polylines: dict[tuple[str, ...], LanePolyline | None] = {}

    def polyline(self, lane_ids: tuple[str, ...]) -> LanePolyline | None:
        """The known lanes of ``lane_ids`` end to end (None when fewer than two distinct points)."""
        if lane_ids not in self._polylines:
            if len(self._polylines) >= self.MAX_POLYLINES:
                self._polylines.clear()
            known = [self.lanes[lane] for lane in lane_ids if lane in self.lanes]
            line = np.zeros((0, 2))
            if known:
                line = np.concatenate([np.asarray(lane.waypoints, dtype=float)[:, :2] for lane in known])
                line = line[np.concatenate(([True], np.hypot(*np.diff(line, axis=0).T) > 1e-9))]
            self._polylines[lane_ids] = LanePolyline(line) if len(line) >= 2 else None
        return self._polylines[lane_ids]


_LAST_INDEX: list[MapIndex] = []


def map_index(msg: MapLanes) -> MapIndex:
    """The index of ``msg``, reused while the same message object comes in."""
    if _LAST_INDEX and _LAST_INDEX[0].msg is msg:
        return _LAST_INDEX[0]
    _LAST_INDEX[:] = [MapIndex(msg)]
    return _LAST_INDEX[0]


def agent_paths(
    area: Area,
    ego: EgoState,
    objects: Sequence[PredictedObject],
    skip: Sequence[bool],
    index: "MapIndex",
    stop_lines: StopLines,
    params: DeciderParams,
) -> list[Path]:
    """Every mode of every agent not in ``skip`` (map frame); slow agents re-predicted along
    the mode's lanes. A mode's points are an (n, 5) array: its trajectory as received (a
    leading slice of it where ``bounded`` cuts it), or the re-predicted one."""
    kinds = set(params.yield_kinds)
    give_way_lanes = {sl.lane: sl for sl in stop_lines.stop_lines if sl.kind in kinds}
    slow = [not skip[i] and abs(obj.object.v) < params.slow_agent_threshold for i, obj in enumerate(objects)]
    # lanes that ego's line gives way to, where the map says: a car waiting there goes before ego
    over_ego = None if area.stop_line.right_of_way_lanes is None else set(area.stop_line.right_of_way_lanes)
    waiting = [
        slow[i] and _waiting_at_own_line(obj, give_way_lanes, over_ego, params) for i, obj in enumerate(objects)
    ]
    queued = _queued_at_own_line(objects, slow, waiting, index, params)
    slow = [s and (not w or q) for s, w, q in zip(slow, waiting, queued, strict=True)]
    for i in _blocked_by_ego(objects, slow, ego, index, params):
        slow[i] = False
    slow_modes: dict[tuple[str, ...], list[int]] = {}  # lane sequence -> agents
    for i, obj in enumerate(objects):
        if slow[i]:
            for mode in obj.modes:
                agents = slow_modes.setdefault(tuple(mode.lane_ids), [])
                if not agents or agents[-1] != i:  # two modes of one agent along the same lanes
                    agents.append(i)
    again: dict[tuple[int, tuple[str, ...]], np.ndarray] = {}
    for key, agents in slow_modes.items():
        pts = _repredict([objects[i].object for i in agents], key, index, params)
        again.update(((i, key), p) for i, p in zip(agents, pts, strict=True))
    received = [
        mode.trajectory for i, obj in enumerate(objects) if not skip[i] and not slow[i] for mode in obj.modes
    ]
    keep = iter(bounded(received, ego, params))
    before = area.lanes_before
    out = []
    for i, obj in enumerate(objects):
        if skip[i]:
            continue
        length, width = obj.object.length, obj.object.width
        for j, mode in enumerate(obj.modes):
            lanes = mode.lane_ids
            if slow[i]:
                points = again[i, tuple(lanes)]
            else:
                k = next(keep)
                points = mode.trajectory if k == len(mode.trajectory) else mode.trajectory[:k]
                if k == 0:
                    continue  # nothing of this mode lies within reach: it meets nothing
            joins = not lanes or not before.isdisjoint(lanes)
            out.append(Path(i, j, points, joins, length, width, float(points[0][4])))
    return out


def point_list(points: "Sequence[Point] | np.ndarray") -> Sequence[Point]:
    """A path's points as a sequence of 5-tuples, whichever form they came in."""
    if isinstance(points, np.ndarray):
        return [tuple(p) for p in points.tolist()]
    return points


def _waiting_at_own_line(
    obj: PredictedObject,
    give_way_lanes: dict[str, StopLine],
    over_ego: set[str] | None,
    params: DeciderParams,
) -> bool:
    """A slow agent near a give-way line of its own keeps waiting there, unless ego's line
    gives way to that lane: then the agent goes as soon as its own priority traffic has
    passed, ego or no ego. A main-road car waiting in the crossroads for oncoming traffic
    before its left turn was taken to stay, and took its gap as ego crossed in front of it
    (crossroads episode 1034: a collision)."""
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


def _queued_at_own_line(
    objects: Sequence[PredictedObject],
    slow: Sequence[bool],
    waiting: Sequence[bool],
    index: "MapIndex",
    params: DeciderParams,
) -> list[bool]:
    """Agents at a give-way line of their own that stand for a slow agent past its line in
    their corridor (within ``blocked_distance``): they go as soon as it goes, whatever the
    line says. An oncoming car going straight stood at its lane's line (there for the left
    turn) behind a left-turner waiting in the junction; kept standing, it was no conflict,
    ego went as the left-turner went, and the straight car, right behind it, hit ego
    (left_turn episode 1040). A car queued behind one waiting at the same line keeps its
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


def _blocked_by_ego(
    objects: Sequence[PredictedObject],
    slow: Sequence[bool],
    ego: EgoState,
    index: "MapIndex",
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


def _corridor(obj: PredictedObject, index: "MapIndex", params: DeciderParams) -> np.ndarray:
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


def _repredict(
    objs: Sequence[TrackedObject], lane_ids: tuple[str, ...], index: "MapIndex", params: DeciderParams
) -> list[np.ndarray]:
    """The authors' rule for slow agents: drive the mode's lanes at least at a fixed speed,
    so a car standing in the roundabout still reaches ego's conflict zone in the check; and,
    beyond it, pulling away at ``slow_agent_acceleration`` up to the first lane's limit: a car
    entering a ring at 4 m/s was taken to stay at 5 m/s while it reached 7.4, and ego merged
    11 m ahead of it (it braked at 4 m/s², roundabout episode 1022 of the closed loop).
    All agents whose mode follows the same lanes are re-predicted at once."""
    first = next((index.lanes[lane] for lane in lane_ids if lane in index.lanes), None)
    limit = first.speed_limit if first is not None else math.inf
    n = int(math.floor(params.reprediction_horizon / params.reprediction_step + 1e-9)) + 1
    times = np.arange(n) * params.reprediction_step
    v0 = np.abs([o.v for o in objs])[:, None]
    # no known limit: no acceleration either (the authors' constant speed)
    accel = params.slow_agent_acceleration if math.isfinite(limit) else 0.0
    dist, speed = pull_away(v0, min(params.slow_agent_speed, limit), accel, limit, times)
    polyline = index.polyline(lane_ids)
    if polyline is not None:
        x0, y0 = np.array([o.x for o in objs]), np.array([o.y for o in objs])
        x, y, yaw = polyline.along(polyline.arc_length(x0, y0)[:, None] + dist)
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
    v0: np.ndarray, floor: float, accel: float, limit: float, t: np.ndarray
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


def decide_with(
    followers_fn: FollowerFn,
    paths_fn: PathFn,
    inputs: DeciderInputs,
    state: DeciderState,
    params: DeciderParams,
    now: float,
) -> tuple[YieldDecision, DeciderState]:
    preds = inputs.predictions
    missing, reason = missing_inputs(inputs, params, now)
    if reason is not None:
        return _wrap(preds, FailSafe(reason=reason, missing_inputs=missing), None), replace(
            state, last_kind="fail_safe"
        )
    ego, route, stop_lines, lanes_msg = inputs.ego, inputs.route, inputs.stop_lines, inputs.lanes
    assert (
        ego is not None and route is not None and stop_lines is not None and lanes_msg is not None
    )
    index = map_index(lanes_msg)
    lanes = index.lanes
    frame = cached_route_frame(route, params)
    s_ego, offset = ego_on_route(frame, ego)
    if not offset <= params.max_route_offset:
        reason = f"ego is {offset:.3g} m from its route (limit {params.max_route_offset} m)"
        return _wrap(preds, FailSafe(reason=reason, missing_inputs=[]), None), replace(
            state, last_kind="fail_safe"
        )
    objects = preds.objects
    # agents out of range are neither followers nor checked: their poses may overflow
    near = [
        math.hypot(o.object.x - ego.pose.x, o.object.y - ego.pose.y) <= params.agent_range
        for o in objects
    ]
    near_f1 = iter(followers_fn(frame, [o for o, k in zip(objects, near, strict=True) if k], params))
    f1 = [next(near_f1) if k else _OUT_OF_RANGE for k in near]
    leader = _leader(objects, f1, s_ego, ego)
    area = find_area(frame, s_ego, stop_lines, lanes, params, ego.dimensions.length / 2.0)
    if area is None:
        agents = [_verdict(objects[i], r, "route_follower") for i, r in enumerate(f1) if r.follower]
        variant = NoYieldArea(horizon=params.planning_horizon, agents=agents)
        return _wrap(preds, variant, leader), DeciderState(last_kind=variant.kind)
    if state.stop_line != area.stop_line.id:
        # a new line starts fresh, but a fail-safe just before still forbids committing
        carried = state.last_kind if state.last_kind == "fail_safe" else None
        state = DeciderState(stop_line=area.stop_line.id, last_kind=carried)
    arrival, speed = arrival_times(frame, s_ego, ego.speed, area.s_end, lanes, params)
    delay = start_delay(state, now, params)
    if delay > 0.0:
        arrival = arrival + delay
    view = EgoView(
        s=s_ego,
        arrival=arrival,
        speed=speed,
        length=ego.dimensions.length,
        width=ego.dimensions.width,
    )
    skip = [r.follower or not k for r, k in zip(f1, near, strict=True)]
    paths = agent_paths(area, ego, objects, skip, index, stop_lines, params)
    results = paths_fn(frame, view, area, paths, params)
    by_agent: dict[int, list[tuple[Path, PathResult]]] = {}
    for p, r in zip(paths, results, strict=True):
        by_agent.setdefault(p.agent, []).append((p, r))
    agents = [
        _verdict(obj, f1[i], "route_follower")
        if f1[i].follower
        else _aggregate(obj, f1[i], by_agent.get(i, []), params)
        for i, obj in enumerate(objects)
    ]
    variant, state = _choose(area, agents, objects, ego, state, params, now)
    return _wrap(preds, variant, leader), state


def _wrap(preds: PredictedObjects, variant, leader: Leader | None) -> YieldDecision:
    return YieldDecision(
        stamp=preds.stamp,
        source_stamp=preds.source_stamp,
        source_seq=preds.source_seq,
        decision=variant,
        leader=leader,
    )


def closing_time(agent_speed, ego_speed, params: DeciderParams):
    """[s] what the following window after ego grows by for an agent at ``agent_speed``
    where ego will be at ``ego_speed`` (floats or arrays): the gap it uses up braking at
    ``follower_deceleration`` to ego's speed, (v_agent - v_ego)² / (2 b v_agent)."""
    closing = np.maximum(agent_speed - ego_speed, 0.0)
    return closing**2 / (2.0 * params.follower_deceleration * np.maximum(agent_speed, 0.1))


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _verdict(
    obj: PredictedObject,
    f1: FollowerResult,
    verdict: str,
    mode: int | None = None,
    r: PathResult | None = None,
) -> AgentVerdict:
    m = obj.modes[mode] if mode is not None else None
    return AgentVerdict(
        track_id=obj.object.track_id,
        verdict=verdict,
        lateral_offset=_finite(f1.b),
        heading_difference=_finite(f1.dtheta),
        mode_index=mode,
        mode_kind=m.kind if m is not None else None,
        probability=m.probability if m is not None else None,
        ttc=_finite(r.ttc) if r is not None else None,
        lateral_gap=_finite(r.lateral_gap) if r is not None else None,
        longitudinal_gap=_finite(r.longitudinal_gap) if r is not None else None,
        conflict_arc_length=max(0.0, r.conflict_s)
        if r is not None and r.conflict_s is not None
        else None,
    )


def _aggregate(
    obj: PredictedObject,
    f1: FollowerResult,
    modes: list[tuple[Path, PathResult]],
    params: DeciderParams,
) -> AgentVerdict:
    """One verdict per agent over all of its modes (paper 4.2.2: every mode counts, not only
    the likeliest), except that a colliding mode less likely than ``min_mode_probability``
    is reported as no conflict. An agent faster than ``stop_mode_speed`` may yet not stop:
    its stop modes' probability counts for each of its other modes in that test."""
    unsure = 0.0
    if abs(obj.object.v) > params.stop_mode_speed:
        unsure = sum(m.probability for m in obj.modes if m.kind == "stop")
    colliding = [
        (r.ttc, p.mode, r)
        for p, r in modes
        if r.collision
        and obj.modes[p.mode].probability + (unsure if obj.modes[p.mode].kind != "stop" else 0.0)
        >= params.min_mode_probability
    ]
    if colliding:
        _, j, r = min(colliding, key=lambda c: (c[0], c[1]))
        return _verdict(obj, f1, "collision", j, r)
    vois = [(p, r) for p, r in modes if r.status == "voi"]
    if vois:
        timed = [(r.ttc, p.mode, r) for p, r in vois if r.ttc is not None]
        if timed:
            _, j, r = min(timed, key=lambda c: (c[0], c[1]))
        else:
            j, r = vois[0][0].mode, vois[0][1]
        return _verdict(obj, f1, "no_conflict", j, r)
    before = [(p, r) for p, r in modes if r.status == "before"]
    if before:
        return _verdict(obj, f1, "enters_before_stop_line", before[0][0].mode)
    return _verdict(obj, f1, "no_intersection")


def _leader(
    objects: Sequence[PredictedObject], f1: list[FollowerResult], s_ego: float, ego: EgoState
) -> Leader | None:
    ahead = [(r.s_along, i) for i, r in enumerate(f1) if r.follower and r.s_along > s_ego]
    if not ahead:
        return None
    s, i = min(ahead)
    o = objects[i].object
    return Leader(
        track_id=o.track_id,
        gap=s - s_ego - ego.dimensions.length / 2.0 - o.length / 2.0,
        speed=o.v * math.cos(f1[i].dtheta),
    )


def _choose(
    area: Area,
    agents: list[AgentVerdict],
    objects: Sequence[PredictedObject],
    ego: EgoState,
    state: DeciderState,
    params: DeciderParams,
    now: float,
):
    line = area.stop_line
    common = dict(
        stop_line=line.id,
        stop_line_kind=line.kind,
        distance_to_stop_line=area.distance,
        agents=agents,
    )
    colliders = [a for a in agents if a.verdict == "collision"]
    min_ttc = min((a.ttc for a in colliders if a.ttc is not None), default=None)
    yield_to = [a.track_id for a in colliders]
    pj = params.pass_judge_distance(ego.speed)
    committed = state.committed
    if (
        params.pass_judge_enabled
        and not committed
        and state.last_kind not in ("yield", "fail_safe")
        and ego.speed > 0.0
        and area.distance < pj
    ):
        committed = True
    # Ego's front is in the conflict area: stopping there blocks the priority traffic that
    # ego would then wait for; the way out is through.
    if params.pass_judge_enabled and area.distance < 0.0:
        committed = True
    # A committed ego that came to a stop before the line (an emergency stop, a leader) can
    # wait there again: until it moves it decides as if not committed (the latch stays).
    standing = area.distance > 0.0 and ego.speed < params.committed_min_speed
    if committed and not standing:
        # an emergency stop only where it still ends before the line, never inside the area
        v = max(ego.speed, 0.0)
        can_stop = area.distance > v * v / (2.0 * params.emergency_deceleration)
        emergency = [
            a for a in colliders if can_stop and a.ttc is not None and a.ttc < params.emergency_ttc
        ]
        if emergency:
            ids = [a.track_id for a in emergency]
            variant = Yield(
                **common,
                yield_to=ids,
                min_ttc=min_ttc,
                held=False,
                reason=(
                    f"emergency past the pass-judge line: TTC {min_ttc:.2f} s < {params.emergency_ttc} s"
                    f" with {_ids(ids)}"
                ),
            )
            return variant, replace(
                state,
                committed=True,
                last_kind="committed",
                last_collision=now,
                yield_to=tuple(ids),
            )
        variant = Committed(**common, pass_judge_distance=pj)
        return variant, replace(state, committed=True, last_kind=variant.kind)
    state = replace(state, committed=committed)
    if colliders:
        reason = (
            f"yield to {_ids(yield_to)}: min TTC {min_ttc:.2f} s inside the safety box, within a time"
            f" window (crossing: {params.time_threshold} s after ego, {params.lead_time_threshold} s"
            f" before; following: {params.follow_time_threshold} s)"
            + _right_of_way_note(line, colliders, objects, params)
        )
        variant = Yield(**common, yield_to=yield_to, min_ttc=min_ttc, held=False, reason=reason)
        return variant, replace(
            state, last_kind="yield", last_collision=now, yield_to=tuple(yield_to)
        )
    if (
        params.hold_enabled
        and state.last_collision is not None
        and now - state.last_collision < params.clear_hold_time
    ):
        clear_for = now - state.last_collision
        variant = Yield(
            **common,
            yield_to=list(state.yield_to),
            min_ttc=None,
            held=True,
            reason=f"held: clear for {clear_for:.2f} s of {params.clear_hold_time} s",
        )
        return variant, replace(state, last_kind="yield")
    variant = Clear(**common)
    return variant, replace(state, last_kind=variant.kind)


def _right_of_way_note(
    line: StopLine,
    colliders: list[AgentVerdict],
    objects: Sequence[PredictedObject],
    params: DeciderParams,
) -> str:
    if not params.right_of_way_check or line.right_of_way_lanes is None:
        return ""
    priority = set(line.right_of_way_lanes)
    lanes_of = {
        o.object.track_id: {lane for m in o.modes for lane in m.lane_ids} | set(o.lane_ids)
        for o in objects
    }
    agree = [a.track_id for a in colliders if lanes_of.get(a.track_id, set()) & priority]
    other = [a.track_id for a in colliders if a.track_id not in agree]
    return f"; map right-of-way: on priority lanes {_ids(agree)}, not {_ids(other)}"


def _ids(ids: Sequence[int], shown: int = 8) -> str:
    if len(ids) <= shown:
        return str(list(ids))
    head = ", ".join(str(i) for i in ids[:shown])
    return f"[{head}, ... {len(ids)} agents]"
