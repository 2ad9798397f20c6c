"""What each agent is to ego: one verdict per agent over all of its modes (paper 4.2.2),
from filter 1 and the path results, and the leader among the route followers."""

import math
from collections.abc import Sequence
from typing import get_args

from giveway.schemas.v1 import AgentVerdict, EgoState, Leader
from giveway.schemas.v1.decision import FilteredVerdict
from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider.agent_paths import Path
from giveway.services.yield_decider.evaluator import FollowerResult, PathResult
from giveway.services.yield_decider.params import DeciderParams


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def agent_verdict(
    obj: PredictedAgent,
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


# What a filter removed: counted in the decision's ``omitted`` unless listed on request.
FILTERED = frozenset(get_args(FilteredVerdict))

# An agent's verdict over its modes: (verdict, the mode and the result it rests on)
Classified = tuple[str, int | None, PathResult | None]


def classify(
    obj: PredictedAgent,
    modes: list[tuple[Path, PathResult]],
    params: DeciderParams,
) -> Classified:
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
        return "collision", j, r
    vois = [(p, r) for p, r in modes if r.status == "voi"]
    if vois:
        timed = [(r.ttc, p.mode, r) for p, r in vois if r.ttc is not None]
        if timed:
            _, j, r = min(timed, key=lambda c: (c[0], c[1]))
        else:
            j, r = vois[0][0].mode, vois[0][1]
        return "no_conflict", j, r
    before = [(p, r) for p, r in modes if r.status == "before"]
    if before:
        return "enters_before_stop_line", before[0][0].mode, None
    return "no_intersection", None, None


def leader_of(
    objects: Sequence[PredictedAgent], f1: list[FollowerResult], s_ego: float, ego: EgoState
) -> Leader | None:
    """The nearest route follower ahead of ego: its gap bumper to bumper along the route and
    its speed along the route."""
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
