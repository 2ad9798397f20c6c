"""Ego's timing (paper eq. 4): when ego would reach each route waypoint if it went now,
from its kinematics; how much later a yielding ego can start; and by how much a faster
agent behind ego widens the following window."""

import math
from dataclasses import dataclass

import numpy as np

from giveway.schemas.v1 import EgoState, Lane
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.memo import DeciderMemo
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame


@dataclass(frozen=True)
class EgoView:
    """Ego as the collision check sees it: its place along the route, its time cost and
    speed at every route waypoint, and its size."""

    s: float  # [m] ego along the route
    arrival: np.ndarray  # [s] when ego would reach each route waypoint going now (inf behind it)
    speed: np.ndarray  # [m/s] ego's speed there (0 behind it)
    length: float
    width: float


def arrival_times(
    frame: RouteFrame,
    *,
    s_ego: float,
    speed: float,
    s_end: float,
    lanes: dict[str, Lane],
    params: DeciderParams,
    memo: DeciderMemo | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Ego's time cost t_n to every route waypoint up to ``s_end`` if it went now, and its
    speed there: from its speed, accelerating at ``ego_acceleration`` up to each lane's
    speed limit (at most ``ego_max_speed``), and braking at ``comfort_deceleration`` ahead
    of a lower limit (a junction's turning lane) so as to be at it there.

    The paper's t_n = D / V holds for an ego at speed; from a stop it would be infinite, and
    any floor speed makes far waypoints too late and near ones too early, so a waiting ego
    misjudges both the gaps it could take and the ones it must not. Kept at its approach
    speed through a turn, ego at 12.5 m/s would be due 2.4 s ahead of an oncoming car that
    it meets 1 s ahead of, slowed to the turn's 8 m/s."""
    out = np.full(len(frame.s), np.inf)
    speeds = np.zeros(len(frame.s))
    k0 = int(np.searchsorted(frame.s, s_ego, side="left"))
    k1 = int(np.searchsorted(frame.s, s_end, side="right")) + 1
    if k0 >= len(frame.s):
        return out, speeds
    s = frame.s[k0:k1]

    def make() -> list[float]:
        return speed_envelope(frame, k1=k1, lanes=lanes, params=params)

    kept = make() if memo is None else memo.kept("speed_envelope", (frame, lanes, params), make, values=(k1,))
    envelope = kept[k0:k1]
    a2, b2 = 2.0 * params.ego_acceleration, 2.0 * params.comfort_deceleration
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


def speed_envelope(frame: RouteFrame, *, k1: int, lanes: dict[str, Lane], params: DeciderParams) -> list[float]:
    """[m/s] the fastest ego may be at each route waypoint before ``k1`` and still brake at
    ``comfort_deceleration`` to every lower limit after it up to ``k1``: each lane's speed
    limit (at most ``ego_max_speed``), lowered from the end backwards. A waypoint's value
    depends only on the waypoints after it, so any slice of it ending at ``k1`` is that
    slice's own envelope."""
    cap = [
        min(lanes[i].speed_limit if i in lanes else params.ego_max_speed, params.ego_max_speed)
        for i in frame.lane_ids[:k1]
    ]
    s, b2 = frame.s[:k1], 2.0 * params.comfort_deceleration
    envelope = list(cap)
    for k in range(len(envelope) - 2, -1, -1):
        envelope[k] = min(envelope[k], math.sqrt(envelope[k + 1] ** 2 + b2 * (s[k + 1] - s[k])))
    return envelope


def start_delay(state: DeciderState, now: float, params: DeciderParams) -> float:
    """[s] how much later than now a yielding ego can start: a Clear moves it only after the
    FSM's hold, ``ego_start_delay`` after the first Clear, and the decision reaches ego
    ``perception_latency`` after the instant it is on (the objects' stamp). Judged as if ego
    went at once, the gap behind ego would be shorter by that hold than checked, and ring
    cars brake hard 10-12 m behind ego after it merges."""
    full = params.ego_start_delay + params.perception_latency
    if state.last_kind in ("yield", "fail_safe"):
        return full
    if state.last_kind == "clear" and state.last_collision is not None:
        # the first Clear came when the decider's own hold ran out
        first_clear = state.last_collision + (params.clear_hold_time if params.hold_enabled else 0.0)
        return min(full, max(0.0, full - (now - first_clear)))
    return 0.0


def ego_view(
    frame: RouteFrame,
    *,
    s_ego: float,
    ego: EgoState,
    s_end: float,
    lanes: dict[str, Lane],
    state: DeciderState,
    now: float,
    params: DeciderParams,
) -> EgoView:
    """Ego's time costs up to ``s_end`` (the end of the conflict zone), started later by what
    is left of the start delay."""
    arrival, speed = arrival_times(
        frame, s_ego=s_ego, speed=ego.speed, s_end=s_end, lanes=lanes, params=params, memo=state.memo
    )
    delay = start_delay(state, now, params)
    if delay > 0.0:
        arrival = arrival + delay
    return EgoView(
        s=s_ego,
        arrival=arrival,
        speed=speed,
        length=ego.dimensions.length,
        width=ego.dimensions.width,
    )


def closing_time(agent_speed, ego_speed, params: DeciderParams):
    """[s] what the following window after ego grows by for an agent at ``agent_speed``
    where ego will be at ``ego_speed`` (floats or arrays): the gap it uses up braking at
    ``follower_deceleration`` to ego's speed, (v_agent - v_ego)² / (2 b v_agent)."""
    closing = np.maximum(agent_speed - ego_speed, 0.0)
    return closing**2 / (2.0 * params.follower_deceleration * np.maximum(agent_speed, 0.1))
