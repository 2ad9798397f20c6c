"""The paths the collision check runs on: every mode of every agent that is not a route
follower, as timed (n, 5) points in the map frame — the received trajectory bounded to
what can matter, or, for a slow agent that does not stand for a reason, its re-prediction;
a mode through a line of its own where the agent gives way to ego stands at that line."""

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from giveway.schemas.v1 import EgoState, StopLine, StopLines
from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider import gives_way
from giveway.services.yield_decider.area import Area
from giveway.services.yield_decider.arrival import AgentTurn
from giveway.services.yield_decider.map_index import MapIndex
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.reprediction import repredicted
from giveway.services.yield_decider.standing import blocked_by_ego, queued_at_own_line, waiting_at_own_line

# (t [s], x [m], y [m], yaw [rad], v [m/s]) as in schemas.v1.common.TimedPoint
Point = tuple[float, float, float, float, float]


# Path is built per mode every cycle: a named tuple, as it constructs several times faster
# than a frozen dataclass.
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
    # (stop line id, deceleration [m/s²] stopping there takes) where the mode stands at a
    # line of its own, giving way to ego; None otherwise
    held: tuple[str, float] | None = None


def point_list(points: Sequence[Point] | np.ndarray) -> Sequence[Point]:
    """A path's points as a sequence of 5-tuples, whichever form they came in."""
    if isinstance(points, np.ndarray):
        return [tuple(p) for p in points.tolist()]
    return points


def agent_paths(
    *,
    area: Area,
    ego: EgoState,
    objects: Sequence[PredictedAgent],
    skip: Sequence[bool],
    index: MapIndex,
    stop_lines: StopLines,
    params: DeciderParams,
    turns: Sequence[AgentTurn | None] | None = None,
    ego_lanes: frozenset[str] = frozenset(),
) -> list[Path]:
    """Every mode of every agent not in ``skip`` (map frame); slow agents re-predicted along
    the mode's lanes. A mode's points are an (n, 5) array: its trajectory as received (a
    leading slice of it where ``bounded`` cuts it), or the re-predicted one; held at a line
    where the agent gives way to a lane of ``ego_lanes`` (ego's route from its own lane on)
    and can still stop (``gives_way``, with ``own_line_give_way``). ``turns``: each agent's
    turn at an all-way stop (giveway.services.yield_decider.arrival)."""
    slow = _to_repredict(
        area=area, ego=ego, objects=objects, skip=skip, index=index, stop_lines=stop_lines, params=params,
        turns=turns,
    )
    again = repredicted(objects, slow, index, params)
    received = [
        mode.trajectory for i, obj in enumerate(objects) if not skip[i] and not slow[i] for mode in obj.modes
    ]
    keep = iter(bounded(received, ego, params))
    before = area.lanes_before
    lines = gives_way.lines_by_lane(stop_lines.stop_lines, params) if params.own_line_give_way and ego_lanes else {}
    out = []
    for i, obj in enumerate(objects):
        if skip[i]:
            continue
        length, width = obj.object.length, obj.object.width
        for j, mode in enumerate(obj.modes):
            lanes = mode.lane_ids
            if slow[i]:
                points = again[i, tuple(lanes), mode.kind == "stop"]
            else:
                k = next(keep)
                points = mode.trajectory if k == len(mode.trajectory) else mode.trajectory[:k]
                if k == 0:
                    continue  # nothing of this mode lies within reach: it meets nothing
            held = None
            if lines:
                points, held = _held(points, lanes, obj, lines=lines, ego_lanes=ego_lanes, area=area, params=params)
            joins = not lanes or not before.isdisjoint(lanes)
            out.append(Path(i, j, points, joins, length, width, float(points[0][4]), held))
    return out


def _held(
    points: Sequence[Point] | np.ndarray,
    lanes: Sequence[str],
    obj: PredictedAgent,
    *,
    lines: dict[str, StopLine],
    ego_lanes: frozenset[str],
    area: Area,
    params: DeciderParams,
) -> tuple[Sequence[Point] | np.ndarray, tuple[str, float] | None]:
    """A mode's points, standing at the line of its own where it gives way to ego, and that
    line with the deceleration stopping there takes (None where it does not)."""
    line = gives_way.line_giving_way(lanes, lines=lines, ego_lanes=ego_lanes, over_ego=area.priority_lanes)
    if line is None:
        return points, None
    need = gives_way.stopping_deceleration(line, obj.object, params)
    if not need <= params.stop_expected_deceleration:
        return points, None
    return gives_way.held_at_line(points, line, obj.object.length, params), (line.id, need)


def _to_repredict(
    *,
    area: Area,
    ego: EgoState,
    objects: Sequence[PredictedAgent],
    skip: Sequence[bool],
    index: MapIndex,
    stop_lines: StopLines,
    params: DeciderParams,
    turns: Sequence[AgentTurn | None] | None = None,
) -> list[bool]:
    """Which agents not in ``skip`` are re-predicted: the slow ones, less those that stand
    for a reason (waiting at their own line and not queued, or blocked by ego). At an
    all-way stop the order decides who waits at its line: one whose turn is before ego's
    does not, one that stopped after ego does."""
    kinds = set(params.yield_kinds)
    give_way_lanes = {sl.lane: sl for sl in stop_lines.stop_lines if sl.kind in kinds}
    slow = [not skip[i] and abs(obj.object.v) < params.slow_agent_threshold for i, obj in enumerate(objects)]
    # lanes that ego's line gives way to, where the map says: a car waiting there goes before ego
    over_ego = area.priority_lanes
    waiting = [
        slow[i] and waiting_at_own_line(obj, give_way_lanes, over_ego, params) for i, obj in enumerate(objects)
    ]
    if turns is not None:
        waiting = [_waits(w, t) for w, t in zip(waiting, turns, strict=True)]
    queued = queued_at_own_line(objects=objects, slow=slow, waiting=waiting, index=index, params=params)
    slow = [s and (not w or q) for s, w, q in zip(slow, waiting, queued, strict=True)]
    for i in blocked_by_ego(objects=objects, slow=slow, ego=ego, index=index, params=params):
        slow[i] = False
    return slow


def _waits(waiting: bool, turn: AgentTurn | None) -> bool:
    """Whether a slow agent waits at its line, its all-way-stop turn ``turn`` considered."""
    if turn is None or turn.turn not in ("first", "after"):
        return waiting
    return turn.turn == "after"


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
    if min(lens) == 0:  # reduceat cannot take an empty trajectory
        return [_first(bad[k0 : k0 + m], m) for k0, m in zip(starts.tolist(), lens, strict=True)]
    # each trajectory's first bad row (its length where none is), all in one reduction
    rows = np.arange(n) - np.repeat(starts, lens)
    return np.minimum.reduceat(np.where(bad, rows, n), starts).clip(max=np.array(lens)).tolist()


def _first(bad: np.ndarray, m: int) -> int:
    hits = np.flatnonzero(bad)
    return int(hits[0]) if len(hits) else m
