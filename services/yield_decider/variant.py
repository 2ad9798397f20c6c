"""The decision result: the closed YieldDecision variant (Yield, Committed, Clear) from the
agents' verdicts at the give-way area, with the memory it carries into the next cycle —
the pass-judge latch, the emergency yield past it, and the hold-clear hysteresis."""

from collections.abc import Sequence
from dataclasses import replace

from giveway.schemas.v1 import AgentVerdict, Clear, Committed, EgoState, StopLine, Yield
from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider.area import Area
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.params import DeciderParams

Variant = Yield | Committed | Clear


def choose(
    *,
    area: Area,
    agents: list[AgentVerdict],
    objects: Sequence[PredictedAgent],
    ego: EgoState,
    state: DeciderState,
    params: DeciderParams,
    now: float,
    omitted: dict[str, int],
) -> tuple[Variant, DeciderState]:
    """The variant for the area and the state after it: past the pass-judge line ego goes
    (or yields in an emergency), otherwise it yields to colliders, holds, or is clear."""
    line = area.stop_line
    common = dict(
        stop_line=line.id,
        stop_line_kind=line.kind,
        distance_to_stop_line=area.distance,
        agents=agents,
        omitted=omitted,
    )
    colliders = [a for a in agents if a.verdict == "collision"]
    min_ttc = min((a.ttc for a in colliders if a.ttc is not None), default=None)
    pj = params.pass_judge_distance(ego.speed)
    committed = _committed(area=area, ego=ego, state=state, params=params, pass_judge=pj)
    # A committed ego that came to a stop before the line (an emergency stop, a leader) can
    # wait there again: until it moves it decides as if not committed (the latch stays). At a
    # stop sign, standing a little past the line is standing at it. After an emergency Yield
    # that holds as soon as ego can stop comfortably before the line again, while a car it
    # braked for still collides: creeping on at the end of that stop, it must not go for it.
    before = area.distance > _before(line, params)
    braked_for = {a.track_id for a in colliders} & set(state.emergency_to)
    standing = before and (
        ego.speed < params.committed_min_speed or (bool(braked_for) and area.distance > pj)
    )
    if committed and not standing:
        return _past_pass_judge(
            common=common,
            colliders=colliders,
            min_ttc=min_ttc,
            pass_judge=pj,
            area=area,
            ego=ego,
            state=state,
            params=params,
            now=now,
        )
    state = replace(state, committed=committed)
    return _yield_or_clear(
        common=common,
        colliders=colliders,
        min_ttc=min_ttc,
        priority=area.priority_lanes,
        objects=objects,
        state=state,
        params=params,
        now=now,
    )


STOP_SIGN_KINDS = ("stop", "all_way_stop")


def _before(line: StopLine, params: DeciderParams) -> float:
    """[m] the distance to ``line`` down to which ego's front is still before it: 0, or
    ``-standing_past_line`` at a stop sign (the line is where a vehicle stops, give or take)."""
    return -params.standing_past_line if line.kind in STOP_SIGN_KINDS else 0.0


def _committed(
    *, area: Area, ego: EgoState, state: DeciderState, params: DeciderParams, pass_judge: float
) -> bool:
    """The pass-judge latch: set once ego, moving and not yielding, is closer to the line
    than it can stop comfortably, or once its front is past the line."""
    committed = state.committed
    if (
        params.pass_judge_enabled
        and not committed
        and state.last_kind not in ("yield", "fail_safe")
        and ego.speed > 0.0
        and area.distance < pass_judge
    ):
        committed = True
    # Ego's front is in the conflict area: stopping there blocks the priority traffic that
    # ego would then wait for; the way out is through.
    if params.pass_judge_enabled and area.distance < 0.0:
        committed = True
    return committed


def _past_pass_judge(
    *,
    common: dict,
    colliders: list[AgentVerdict],
    min_ttc: float | None,
    pass_judge: float,
    area: Area,
    ego: EgoState,
    state: DeciderState,
    params: DeciderParams,
    now: float,
) -> tuple[Variant, DeciderState]:
    """A committed ego goes, unless a collision below ``emergency_ttc`` can still be avoided
    by an emergency stop that ends before the line."""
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
            emergency_to=tuple(ids),
            last_kind="committed",
            last_collision=now,
            yield_to=tuple(ids),
        )
    variant = Committed(**common, pass_judge_distance=pass_judge)
    return variant, replace(state, committed=True, last_kind=variant.kind)


def _yield_or_clear(
    *,
    common: dict,
    colliders: list[AgentVerdict],
    min_ttc: float | None,
    priority: frozenset[str] | None,
    objects: Sequence[PredictedAgent],
    state: DeciderState,
    params: DeciderParams,
    now: float,
) -> tuple[Variant, DeciderState]:
    """Yield to the colliders; with none, keep yielding until clear for ``clear_hold_time``;
    then Clear."""
    if colliders:
        yield_to = [a.track_id for a in colliders]
        reason = (
            f"yield to {_ids(yield_to)}: min TTC {min_ttc:.2f} s inside the safety box, within a time"
            f" window (crossing: {params.time_threshold} s after ego, {params.lead_time_threshold} s"
            f" before; following: {params.follow_time_threshold} s after ego,"
            f" {params.follow_lead_time_threshold} s before)"
            + _right_of_way_note(priority, colliders, objects, params)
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
    priority: frozenset[str] | None,
    colliders: list[AgentVerdict],
    objects: Sequence[PredictedAgent],
    params: DeciderParams,
) -> str:
    """The map's view of the colliders, where it names the lanes with priority over ego's
    link: which of them are on those lanes and which are not (informative only)."""
    if not params.right_of_way_check or priority is None:
        return ""
    lanes_of = {
        o.object.track_id: {lane for m in o.modes for lane in m.lane_ids} | set(o.lane_ids)
        for o in objects
    }
    agree = [a.track_id for a in colliders if lanes_of.get(a.track_id, set()) & priority]
    other = [a.track_id for a in colliders if a.track_id not in agree]
    return f"; map right-of-way: on priority lanes {_ids(agree)}, not {_ids(other)}"


def _ids(ids: Sequence[int], shown: int = 8) -> str:
    """Track ids for a reason text, the first ``shown`` of them and a count beyond."""
    if len(ids) <= shown:
        return str(list(ids))
    head = ", ".join(str(i) for i in ids[:shown])
    return f"[{head}, ... {len(ids)} agents]"
