"""What the explaining figure shows, from a recording (pure: recorded messages in, plain
series out)."""

import math
from dataclasses import dataclass, field

from giveway.record.reader import Recorded
from giveway.schemas.v1 import BehaviorState, EgoState, MapLanes, ObjectList, StopLines, YieldDecision

NEAR = 60.0  # [m] other vehicles' paths are drawn within this distance of the stop line ego yields at
MOVING = 0.5  # [m/s] ego counts as stopped below 0.1 m/s after it was faster than this


@dataclass
class EpisodeData:
    lanes: MapLanes | None = None
    stops: StopLines | None = None
    t: list[float] = field(default_factory=list)  # [s] one per step: ego's stamp - t0
    xy: list[tuple[float, float]] = field(default_factory=list)  # ego's centre
    speed: list[float] = field(default_factory=list)  # [m/s] ego
    state: list[str | None] = field(default_factory=list)  # the FSM's answer to the step
    target: list[float | None] = field(default_factory=list)  # [m/s] its target speed
    decision: list[str | None] = field(default_factory=list)  # the decision's kind
    min_ttc: list[float | None] = field(default_factory=list)  # [s] smallest TTC of its agents
    ttc_agent: list[int | None] = field(default_factory=list)
    others: dict[int, list[tuple[float, float]]] = field(default_factory=dict)  # track -> path near the area
    stop_line: str | None = None  # the line the first yield was for
    stopped: list[int] = field(default_factory=list)  # step indices where ego stopped
    went: list[int] = field(default_factory=list)  # ... and went again


def _first_per_source(messages: list[Recorded], path: str) -> dict[float, object]:
    out: dict[float, object] = {}
    for r in messages:
        msg = r.envelope.message
        if r.stream.path == path and getattr(msg, "source_stamp", None) is not None:
            out.setdefault(round(msg.source_stamp, 6), msg)
    return out


def _smallest_ttc(d: YieldDecision | None) -> tuple[float | None, int | None]:
    agents = [a for a in (d.decision.agents if d else []) if a.ttc is not None]
    best = min(agents, key=lambda a: a.ttc) if agents else None
    return (best.ttc, best.track_id) if best else (None, None)


def episode_data(
    messages: list[Recorded], *, since: float, t0: float, until: float = math.inf
) -> EpisodeData:
    """The steps from pipeline time ``since`` to ``until`` (``t`` = stamp - ``t0``), with the
    FSM's and the decider's answer to each, the map they had, and where ego stopped and went."""
    data = EpisodeData()
    states = _first_per_source(messages, "behavior/state")
    decisions = _first_per_source(messages, "decision/yield")
    for r in messages:
        msg = r.envelope.message
        if isinstance(msg, MapLanes) and not data.t:
            data.lanes = msg  # the newest map before the episode's first step
        elif isinstance(msg, StopLines) and not data.t:
            data.stops = msg
        elif isinstance(msg, EgoState) and since <= msg.stamp <= until:
            _add_step(data, msg, states.get(round(msg.stamp, 6)), decisions.get(round(msg.stamp, 6)), t0)
    data.stop_line = next((getattr(decisions[k].decision, "stop_line", None) for k in sorted(decisions)
                           if since <= k <= until and decisions[k].decision.kind == "yield"), None)
    data.others = _others_near(messages, data, since, until)
    data.stopped, data.went = stops_and_goes(data.speed)
    return data


def _add_step(data: EpisodeData, ego: EgoState, state: BehaviorState | None, decision: YieldDecision | None,
              t0: float) -> None:
    ttc, agent = _smallest_ttc(decision)
    data.t.append(ego.stamp - t0)
    data.xy.append((ego.pose.x, ego.pose.y))
    data.speed.append(ego.speed)
    data.state.append(state.state if state else None)
    data.target.append(state.target_speed if state else None)
    data.decision.append(decision.decision.kind if decision else None)
    data.min_ttc.append(ttc)
    data.ttc_agent.append(agent)


def _others_near(
    messages: list[Recorded], data: EpisodeData, since: float, until: float
) -> dict[int, list[tuple[float, float]]]:
    """Each other vehicle's path within ``NEAR`` of the stop line ego first yielded at (of
    ego's first position when it never yielded)."""
    centre = data.xy[0] if data.xy else (0.0, 0.0)
    line = next((s for s in (data.stops.stop_lines if data.stops else []) if s.id == data.stop_line), None)
    if line is not None:
        centre = (line.pose.x, line.pose.y)
    out: dict[int, list[tuple[float, float]]] = {}
    for r in messages:
        msg = r.envelope.message
        if isinstance(msg, ObjectList) and since <= msg.stamp <= until:
            for o in msg.objects:
                if math.hypot(o.x - centre[0], o.y - centre[1]) <= NEAR:
                    out.setdefault(o.track_id, []).append((o.x, o.y))
    return out


def stops_and_goes(speed: list[float], stopped_below: float = 0.1) -> tuple[list[int], list[int]]:
    """Step indices where ego came to a stop after moving faster than ``MOVING``, and where
    it moved off again."""
    stops, goes, moving, halted = [], [], False, False
    for i, v in enumerate(speed):
        if v > MOVING:
            if halted:
                goes.append(i)
            moving, halted = True, False
        elif v < stopped_below and moving and not halted:
            stops.append(i)
            halted = True
    return stops, goes
