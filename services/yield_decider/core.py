"""The decider's core entry: ``decide(inputs, state, params, now)`` runs the method's steps
in order — inputs, route frame, filter 1 and the leader, the yield area, ego's timing, the
agent paths, filter 2 and the collision check, the verdicts, the variant — with the
vectorised evaluator. ``decide_with`` takes any evaluator (``reference`` plugs in its loops).

Pure: no Zenoh, no clock; ``now`` is pipeline time. The only memory is the state, passed in
and returned.
"""

import math
from collections.abc import Sequence
from dataclasses import replace

from giveway.schemas.v1 import (
    AgentVerdict,
    Clear,
    Committed,
    EgoState,
    FailSafe,
    GivingWay,
    Lane,
    Leader,
    NoYieldArea,
    StopLines,
    Yield,
    YieldDecision,
)
from giveway.schemas.v3 import PredictedAgent, PredictedObjects
from giveway.services.yield_decider import arrival, horizon, vectorised
from giveway.services.yield_decider.agent_paths import Path, agent_paths
from giveway.services.yield_decider.area import Area, find_area
from giveway.services.yield_decider.evaluator import (
    OUT_OF_RANGE,
    FollowerFn,
    FollowerResult,
    PathFn,
    PathResult,
)
from giveway.services.yield_decider.inputs import DeciderInputs, DeciderState, map_problem, missing_inputs
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame, ego_on_route
from giveway.services.yield_decider.timing import ego_view
from giveway.services.yield_decider.variant import choose
from giveway.services.yield_decider.verdict import FILTERED, agent_verdict, classify, leader_of

__all__ = ["decide", "decide_with"]


def decide(
    inputs: DeciderInputs, state: DeciderState, params: DeciderParams, now: float
) -> tuple[YieldDecision, DeciderState]:
    """One decision with the vectorised evaluator, and the state for the next cycle."""
    return decide_with(
        inputs,
        state,
        params,
        now,
        followers_fn=vectorised.route_followers,
        paths_fn=vectorised.check_paths,
    )


def decide_with(
    inputs: DeciderInputs,
    state: DeciderState,
    params: DeciderParams,
    now: float,
    *,
    followers_fn: FollowerFn,
    paths_fn: PathFn,
) -> tuple[YieldDecision, DeciderState]:
    """One decision with the evaluator ``followers_fn`` (filter 1) and ``paths_fn`` (filter 2
    and the collision check)."""
    preds = inputs.predictions
    missing, reason = missing_inputs(inputs, params, now)
    if reason is not None:
        return _fail_safe(preds, state, reason, missing)
    ego, route, stop_lines, lanes_msg = inputs.ego, inputs.route, inputs.stop_lines, inputs.lanes
    assert (
        ego is not None and route is not None and stop_lines is not None and lanes_msg is not None
    )
    index = state.memo.map_index(lanes_msg)
    lanes = index.lanes
    frame = state.memo.route_frame(route, params)
    s_ego, offset = ego_on_route(frame, ego)
    if not offset <= params.max_route_offset:
        reason = f"ego is {offset:.3g} m from its route (limit {params.max_route_offset} m)"
        return _fail_safe(preds, state, reason, [])
    ahead = _lanes_ahead(frame, s_ego - ego.dimensions.length, s_ego + params.planning_horizon)
    other_map = map_problem(route_lanes=ahead, lanes=lanes, lanes_msg=lanes_msg, stop_lines=stop_lines)
    if other_map is not None:
        return _fail_safe(preds, state, other_map, ["map/lanes"])
    objects = preds.objects
    near, f1 = _followers(followers_fn, frame=frame, objects=objects, ego=ego, params=params)
    leader = leader_of(objects, f1, s_ego, ego)
    area = find_area(
        frame, s_ego=s_ego, stop_lines=stop_lines, lanes=lanes, params=params, front=ego.dimensions.length / 2.0,
        candidates=state.memo.line_areas(frame, stop_lines=stop_lines, lanes=lanes, params=params),
    )
    if area is None:
        agents, omitted = _listed(
            [(i, "route_follower", None, None) for i, r in enumerate(f1) if r.follower], objects=objects, f1=f1,
            params=params,
        )
        variant = NoYieldArea(horizon=params.planning_horizon, agents=agents, omitted=omitted)
        return _wrap(preds, variant, leader), DeciderState(last_kind=variant.kind, memo=state.memo)
    if state.stop_line != area.stop_line.id:
        # a new line starts fresh, but a fail-safe just before still forbids committing
        carried = state.last_kind if state.last_kind == "fail_safe" else None
        state = DeciderState(stop_line=area.stop_line.id, last_kind=carried, memo=state.memo)
    view = ego_view(
        frame, s_ego=s_ego, ego=ego, s_end=area.s_end, lanes=lanes, state=state, now=now, params=params
    )
    turns, state = _all_way_stop(
        area=area, ego=ego, objects=objects, stop_lines=stop_lines, lanes=lanes, state=state, params=params, now=now
    )
    skip = [r.follower or not k for r, k in zip(f1, near, strict=True)]
    if turns is not None:
        waits = state.arrivals.ego is not None  # ego stopped first: those still coming wait their turn
        skip = [s or (waits and t is not None and t.turn == "approaching") for s, t in zip(skip, turns, strict=True)]
    paths = agent_paths(
        area=area, ego=ego, objects=objects, skip=skip, index=index, stop_lines=stop_lines, params=params,
        turns=turns, ego_lanes=_lanes_ahead(frame, s_ego - ego.dimensions.length),
    )
    results = paths_fn(frame, view, area, paths, params)
    agents, omitted = _verdicts(objects=objects, f1=f1, paths=paths, results=results, params=params)
    if turns is not None:
        agents = arrival.insist(agents, turns)
    variant, state = choose(
        area=area, agents=agents, omitted=omitted, objects=objects, ego=ego, state=state, params=params, now=now
    )
    if isinstance(variant, Clear | Yield | Committed):
        variant = variant.model_copy(update={"giving_way": _giving_way(objects, paths)})
    if turns is not None and isinstance(variant, Yield) and not variant.held:
        variant = variant.model_copy(update={"reason": (variant.reason + arrival.note(turns, variant.yield_to))[:500]})
    if isinstance(variant, Clear):
        variant, state = _edge_of_perception(
            variant, area=area, view=view, ego=ego, lanes=lanes, frame=frame, state=state, params=params, now=now
        )
    return _wrap(preds, variant, leader), state


def _giving_way(objects: Sequence[PredictedAgent], paths: list[Path]) -> list[GivingWay]:
    """The agents with modes standing at a line of their own, in the agents' order."""
    held: dict[int, tuple[str, float, list[int]]] = {}
    for p in paths:
        if p.held is not None:
            held.setdefault(p.agent, (*p.held, []))[2].append(p.mode)
    return [
        GivingWay(track_id=objects[i].object.track_id, stop_line=line, modes=modes, deceleration=need)
        for i, (line, need, modes) in sorted(held.items())
    ]


def _lanes_ahead(frame: RouteFrame, s_from: float, s_to: float = math.inf) -> frozenset[str]:
    """The route's lanes from arc length ``s_from`` [m] on (up to ``s_to``)."""
    return frozenset(sp.lane for sp in frame.spans if sp.s_end > s_from and sp.s_start < s_to)


def _edge_of_perception(
    variant: Clear,
    *,
    area: Area,
    view,
    ego: EgoState,
    lanes: dict[str, Lane],
    frame: RouteFrame,
    state: DeciderState,
    params: DeciderParams,
    now: float,
) -> tuple[Clear | Yield, DeciderState]:
    """A Clear becomes a Yield when a vehicle just beyond perception could come too soon
    (``horizon``); the hold then runs from now, as after a seen collider."""
    edges = horizon.edge_vehicles(area=area, view=view, ego=ego, lanes=lanes, frame=frame, params=params)
    binding = [e for e in edges if e.binding]
    if not binding:
        return variant, state
    assert params.perception_range is not None
    out = Yield(
        stop_line=variant.stop_line,
        stop_line_kind=variant.stop_line_kind,
        distance_to_stop_line=variant.distance_to_stop_line,
        agents=variant.agents,
        omitted=variant.omitted,
        giving_way=variant.giving_way,
        yield_to=[],
        min_ttc=None,
        held=False,
        reason=horizon.reason(binding, params.perception_range)[:500],
    )
    return out, replace(state, last_kind="yield", last_collision=now, yield_to=())


def _all_way_stop(
    *,
    area: Area,
    ego: EgoState,
    objects: Sequence[PredictedAgent],
    stop_lines: StopLines,
    lanes: dict[str, Lane],
    state: DeciderState,
    params: DeciderParams,
    now: float,
) -> tuple[list[arrival.AgentTurn | None] | None, DeciderState]:
    """Each agent's turn where ego's line is an all-way stop (None elsewhere), and the
    state with this cycle's arrivals."""
    if area.stop_line.kind != arrival.KIND:
        return None, state
    book = arrival.ego_arrival(state.arrivals, distance=area.distance, ego=ego, params=params, now=now)
    lines = arrival.junction_lines(area.stop_line, stop_lines, params, lanes=lanes)
    turns, book = arrival.turns(book, ego_line=area.stop_line, lines=lines, objects=objects, params=params, now=now)
    return turns, replace(state, arrivals=book)


def _fail_safe(
    preds: PredictedObjects, state: DeciderState, reason: str, missing: list[str]
) -> tuple[YieldDecision, DeciderState]:
    return _wrap(preds, FailSafe(reason=reason, missing_inputs=missing), None), replace(
        state, last_kind="fail_safe"
    )


def _followers(
    followers_fn: FollowerFn,
    *,
    frame: RouteFrame,
    objects: Sequence[PredictedAgent],
    ego: EgoState,
    params: DeciderParams,
) -> tuple[list[bool], list[FollowerResult]]:
    """Which agents are within ``agent_range`` of ego, and filter 1 for each (agents out of
    range are neither followers nor checked: their poses may overflow)."""
    near = [
        math.hypot(o.object.x - ego.pose.x, o.object.y - ego.pose.y) <= params.agent_range
        for o in objects
    ]
    near_f1 = iter(followers_fn(frame, [o for o, k in zip(objects, near, strict=True) if k], params))
    return near, [next(near_f1) if k else OUT_OF_RANGE for k in near]


def _verdicts(
    *,
    objects: Sequence[PredictedAgent],
    f1: list[FollowerResult],
    paths: list[Path],
    results: list[PathResult],
    params: DeciderParams,
) -> tuple[list[AgentVerdict], dict[str, int]]:
    """One verdict per agent, in the agents' order: followers as such, the others over the
    results of their modes' paths; listed, or counted where a filter removed the agent."""
    by_agent: dict[int, list[tuple[Path, PathResult]]] = {}
    for p, r in zip(paths, results, strict=True):
        by_agent.setdefault(p.agent, []).append((p, r))
    classified = [
        (i, "route_follower", None, None) if f1[i].follower
        else (i, *classify(obj, by_agent[i], params)) if i in by_agent
        else (i, "no_intersection", None, None)  # no mode was checked: what classify says of none
        for i, obj in enumerate(objects)
    ]
    return _listed(classified, objects=objects, f1=f1, params=params)


def _listed(
    classified: list[tuple[int, str, int | None, PathResult | None]],
    *,
    objects: Sequence[PredictedAgent],
    f1: list[FollowerResult],
    params: DeciderParams,
) -> tuple[list[AgentVerdict], dict[str, int]]:
    """The verdicts the decision lists (the vehicles of interest; every agent with
    ``list_filtered_agents``) and the count of the others by verdict."""
    listed: list[AgentVerdict] = []
    omitted: dict[str, int] = {}
    for i, verdict, mode, r in classified:
        if verdict in FILTERED and not params.list_filtered_agents:
            omitted[verdict] = omitted.get(verdict, 0) + 1
        else:
            listed.append(agent_verdict(objects[i], f1[i], verdict, mode, r))
    return listed, omitted


def _wrap(preds: PredictedObjects, variant, leader: Leader | None) -> YieldDecision:
    """The variant as the message for the predictions it answers."""
    return YieldDecision(
        stamp=preds.stamp,
        source_stamp=preds.source_stamp,
        source_seq=preds.source_seq,
        decision=variant,
        leader=leader,
    )
