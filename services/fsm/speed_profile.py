"""The longitudinal command of a state: a target speed toward the stop point d ahead that
may rise to v = sqrt(2·brake_start_decel·d) and above that brakes with the smallest
deceleration that, grown by at most ``max_jerk·dt`` per call, stops ego at the point; it
never exceeds ``max_decel`` outside EmergencyStop."""

import math

from giveway.schemas.v1.behavior import StateName
from giveway.services.fsm.step import Step
from giveway.services.fsm.stopping import required_decel
from giveway.services.fsm.types import WAIT_STATES


def track_speed(s: Step, v_des: float) -> float:
    """New speed toward ``v_des``: ``max_accel`` up, jerk-limited ``max_decel`` down."""
    p, v, dt = s.p, s.speed, s.dt
    if v_des >= v:
        return min(v_des, v + p.max_accel * dt)
    a = min(p.max_decel, s.decel + p.max_jerk * dt)
    return max(v_des, v - a * dt)


def approach_speed(s: Step, stop_point: float, cap: float) -> float:
    """New speed on the way to a standstill ``stop_point`` [m] ahead."""
    p, v, dt = s.p, s.speed, s.dt
    approach = math.sqrt(2.0 * p.brake_start_decel * max(stop_point, 0.0))
    if cap < approach and v > cap:
        return track_speed(s, cap)
    if v <= approach:
        return min(approach, cap, v + p.max_accel * dt)
    need = required_decel(v, s.decel, stop_point, p.max_decel, p.max_jerk)
    a = min(need, s.decel + p.max_jerk * dt)
    return max(0.0, v - a * dt)


def command(s: Step, name: StateName) -> tuple[float, float | None]:
    """Target speed and stop distance for ``name``."""
    p = s.p
    cap = min(p.cruise_speed, s.follow_cap())
    if name == "EmergencyStop":
        v = max(s.speed, s.measured)
        return max(0.0, v - p.max_emergency_decel * s.dt), v * v / (2.0 * p.max_emergency_decel)
    if name in ("Forward", "Follow"):
        gap = (
            None
            if s.leader is None or name == "Forward"
            else s.leader.gap - p.follow_standstill_gap
        )
        return track_speed(s, cap), gap
    point = s.stop_point(name)
    if s.situation == "fail_safe":
        cap = min(cap, s.speed)  # without a fresh decision ego never speeds up, not even to creep
    if name in WAIT_STATES:
        return track_speed(s, 0.0), point if point is not None else 0.0
    if point is None:  # a stop state without any stop point left: a comfortable stop
        point = s.speed * s.speed / (2.0 * p.brake_start_decel)
    return approach_speed(s, point, cap), point
