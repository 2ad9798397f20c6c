"""All-way stops: whose turn it is. Every vehicle stops at its line; they go in the order
they stopped, a tie going to the vehicle on the right, as the traffic code says (with an
oncoming one, or one on the left, ego goes; should it go too, it is moving and checked).

Each cycle at an all-way-stop area, every agent on a lane that ends at another all-way-stop
line of the same junction (lines within ``all_way_stop_radius`` of ego's) gets a turn:

- ``first``: it stopped at its line before ego did (or ego has not stopped yet): it goes
  first, so it is not taken to keep standing there; the collision check runs on it as on
  any slow agent, moving off along its lanes, and a path of it that crosses ego's is a
  reason to yield whatever its timing (a human with the turn may take a while to go) —
  unless it has stood there ``turn_wait_limit`` since ego stopped: then ego goes.
- ``after``: it stopped after ego: it waits for ego, as a car waiting at its own line does.
- ``approaching``: it is still coming to its line and can stop there at no more than
  ``stop_expected_deceleration``; once ego has stopped at its own line, it is not checked:
  it will have to stop and wait its turn.
- ``violator``: it comes to its line too fast to stop there (or within
  ``standing_past_line`` past it): a crossing path of it is a reason to yield whatever its
  timing: it is never raced.
- ``going``: it is moving off its line after a stop, or well past it: checked as any
  moving agent.

The arrival times are memory (``Arrivals``, in the decider's state): pipeline time of the
first cycle a vehicle was found standing at its line, kept while it is on its approach. A vehicle
standing a little past its line (up to ``standing_past_line``) is at that line.

Pure: no clock, ``now`` is pipeline time.
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from giveway import geometry
from giveway.schemas.v1 import AgentVerdict, EgoState, Lane, StopLine, StopLines
from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider.params import DeciderParams

KIND = "all_way_stop"
Turn = Literal["first", "after", "approaching", "violator", "going"]
INSIST: frozenset[str] = frozenset({"first", "violator"})  # a crossing path is yielded to, whatever its timing


@dataclass(frozen=True)
class Arrivals:
    """When ego and the agents stopped at their lines of one all-way stop."""

    ego: float | None = None  # [s] pipeline time ego stopped at its line
    agents: tuple[tuple[int, float], ...] = ()  # (track id, [s] when it stopped at its line)


@dataclass(frozen=True)
class AgentTurn:
    """One agent's turn at the all-way stop, and what it rests on."""

    track_id: int
    turn: Turn
    line: str  # the agent's own all-way-stop line
    arrived: float | None  # [s] pipeline time it stopped there, if it did
    why: str


def junction_lines(
    ego_line: StopLine,
    stop_lines: StopLines,
    params: DeciderParams,
    lanes: Mapping[str, Lane] | None = None,
) -> dict[str, StopLine]:
    """The other all-way-stop lines of ego's junction (within ``all_way_stop_radius`` of ego's
    line), by the lane they end and, with ``lanes``, by the lanes that start at them: a
    vehicle standing a little past its line is already on one of those."""
    out: dict[str, StopLine] = {}
    for line in stop_lines.stop_lines:
        if line.kind != KIND or line.id == ego_line.id or line.lane == ego_line.lane:
            continue
        if math.hypot(line.pose.x - ego_line.pose.x, line.pose.y - ego_line.pose.y) <= params.all_way_stop_radius:
            out[line.lane] = line
    if lanes is not None:
        past = {succ: line for lane, line in out.items() if lane in lanes for succ in lanes[lane].successors}
        out.update({succ: line for succ, line in past.items() if succ not in out})
    return out


def front_past(line: StopLine, x: float, y: float, length: float) -> float:
    """[m] how far a vehicle's front (centre ``x``, ``y``, ``length``) is past ``line`` along
    the line's lane direction; negative before it."""
    c, s = math.cos(line.pose.yaw), math.sin(line.pose.yaw)
    return (x - line.pose.x) * c + (y - line.pose.y) * s + length / 2.0


def ego_arrival(book: Arrivals, *, distance: float, ego: EgoState, params: DeciderParams, now: float) -> Arrivals:
    """The book with ego's arrival: the first cycle ego stands (below ``arrival_speed``) with
    its front at most ``arrival_distance`` before its line or ``standing_past_line`` past it."""
    if book.ego is not None:
        return book
    at_line = -params.standing_past_line <= distance <= params.arrival_distance
    if at_line and abs(ego.speed) < params.arrival_speed:
        return Arrivals(ego=now, agents=book.agents)
    return book


def turns(
    book: Arrivals,
    *,
    ego_line: StopLine,
    lines: dict[str, StopLine],
    objects: Sequence[PredictedAgent],
    params: DeciderParams,
    now: float,
) -> tuple[list[AgentTurn | None], Arrivals]:
    """Each agent's turn (None: not at this junction's other lines) and the book after this
    cycle: agents standing at their line keep their first arrival, the others leave it."""
    before = dict(book.agents)
    kept: dict[int, float] = {}
    out: list[AgentTurn | None] = []
    for obj in objects:
        line = next((lines[lane] for lane in obj.lane_ids if lane in lines), None)
        if line is None:
            out.append(None)  # not on an approach of this junction (in it, or elsewhere)
            continue
        o = obj.object
        past = front_past(line, o.x, o.y, o.length)
        speed, tid = abs(o.v), o.track_id
        at_line = -params.arrival_distance <= past <= params.standing_past_line
        if at_line and speed < params.arrival_speed:
            kept[tid] = before.get(tid, now)
            out.append(_order(tid, line, kept[tid], ego_line=ego_line, ego_t=book.ego, params=params, now=now))
        elif tid in before:
            kept[tid] = before[tid]  # stood there, now moving off: its turn, taken
            out.append(AgentTurn(tid, "going", line.id, before[tid], "moving off its line"))
        elif past > params.standing_past_line:
            out.append(AgentTurn(tid, "going", line.id, None, "past its line"))
        else:  # a stop up to standing_past_line past the line is a stop at it
            out.append(_coming(tid, line, gap=params.standing_past_line - past, speed=speed, params=params))
    return out, Arrivals(ego=book.ego, agents=tuple(sorted(kept.items())))


def _coming(tid: int, line: StopLine, *, gap: float, speed: float, params: DeciderParams) -> AgentTurn:
    """An agent still coming to its line, ``gap`` [m] of room left to stop at it, at ``speed`` [m/s]."""
    need = speed * speed / (2.0 * max(gap, 1e-3))
    if need <= params.stop_expected_deceleration:
        return AgentTurn(tid, "approaching", line.id, None, f"can stop at its line ({need:.1f} m/s² needed)")
    return AgentTurn(tid, "violator", line.id, None, f"too fast to stop at its line ({need:.1f} m/s² needed)")


def _order(
    tid: int,
    line: StopLine,
    arrived: float,
    *,
    ego_line: StopLine,
    ego_t: float | None,
    params: DeciderParams,
    now: float,
) -> AgentTurn:
    """The turn of an agent standing at its line since ``arrived``, against ego's arrival."""
    if ego_t is None:
        return AgentTurn(tid, "first", line.id, arrived, "stopped at its line, ego has not yet")
    lead = ego_t - arrived
    side = side_of(ego_line, line)
    if lead < -params.arrival_tie:
        return AgentTurn(tid, "after", line.id, arrived, f"stopped {-lead:.1f} s after ego")
    if lead <= params.arrival_tie and side != "on ego's right":
        return AgentTurn(tid, "after", line.id, arrived, f"stopped with ego, {side}: ego's turn")
    if now - ego_t > params.turn_wait_limit:
        return AgentTurn(tid, "after", line.id, arrived, f"has not taken its turn in {now - ego_t:.1f} s")
    if lead > params.arrival_tie:
        return AgentTurn(tid, "first", line.id, arrived, f"stopped {lead:.1f} s before ego")
    return AgentTurn(tid, "first", line.id, arrived, "stopped with ego, on ego's right: its turn")


def side_of(ego_line: StopLine, line: StopLine) -> str:
    """Where a line's traffic comes from, seen from ego's (giveway.geometry.approach_side):
    ``on ego's right``, ``left``, ``oncoming`` or ``same way``."""
    side = geometry.approach_side(ego_line.pose.yaw, line.pose.yaw)
    return "on ego's right" if side == "right" else side


def insist(agents: Sequence[AgentVerdict], agent_turns: Sequence[AgentTurn | None]) -> list[AgentVerdict]:
    """The verdicts with a crossing path (``no_conflict``: it meets ego's path outside the
    time window) of an agent whose turn is before ego's, or that runs its line, made a
    ``collision``: ego waits for it to go."""
    by_id = {t.track_id: t for t in agent_turns if t is not None and t.turn in INSIST}
    return [
        a.model_copy(update={"verdict": "collision"}) if a.verdict == "no_conflict" and a.track_id in by_id else a
        for a in agents
    ]


def note(agent_turns: Sequence[AgentTurn | None], yield_to: Sequence[int]) -> str:
    """The yield reason's all-way-stop part: whose turn it is and why."""
    by_id = {t.track_id: t for t in agent_turns if t is not None}
    said = [f"{tid} {by_id[tid].why}" for tid in yield_to if tid in by_id]
    return f"; all-way stop: {', '.join(said)}" if said else ""
