"""The comfortable stop this FSM commands, as kinematics: the distance to standstill when
the deceleration grows at most ``max_jerk`` up to ``max_decel``, and the smallest
deceleration plateau that stops within a given distance."""

import math


def stopping_distance(speed: float, decel: float, max_decel: float, max_jerk: float) -> float:
    """[m] to standstill from ``speed`` [m/s] when the deceleration ``decel`` [m/s²] may grow
    by ``max_jerk`` [m/s³] up to ``max_decel`` [m/s²] (the comfortable stop this FSM commands)."""
    v, a0 = max(speed, 0.0), min(max(decel, 0.0), max_decel)
    if v == 0.0:
        return 0.0
    ramp = (max_decel - a0) / max_jerk
    lost = a0 * ramp + 0.5 * max_jerk * ramp * ramp
    if lost >= v:  # standstill before the deceleration reaches max_decel
        ramp = (-a0 + math.sqrt(a0 * a0 + 2.0 * max_jerk * v)) / max_jerk
        return v * ramp - 0.5 * a0 * ramp * ramp - max_jerk * ramp**3 / 6.0
    covered = v * ramp - 0.5 * a0 * ramp * ramp - max_jerk * ramp**3 / 6.0
    rest = v - lost
    return covered + rest * rest / (2.0 * max_decel)


def required_decel(
    speed: float, decel: float, distance: float, max_decel: float, max_jerk: float
) -> float:
    """[m/s²] the smallest deceleration plateau that, reached from ``decel`` at ``max_jerk``,
    stops ``speed`` within ``distance`` [m]; ``max_decel`` if even that is not enough."""
    if distance <= 1e-6:
        return max_decel
    lo, hi = 1e-3, max_decel
    if stopping_distance(speed, min(decel, hi), hi, max_jerk) >= distance:
        return max_decel
    if stopping_distance(speed, min(decel, lo), lo, max_jerk) <= distance:
        return lo
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if stopping_distance(speed, min(decel, mid), mid, max_jerk) > distance:
            lo = mid
        else:
            hi = mid
    return hi
