"""Ego's longitudinal model on a recorded drive, and poses along its route's centreline."""

import math

import numpy as np
import pytest

from giveway.replay.longitudinal import Centreline, Limits, Motion, step

LIMITS = Limits(max_accel=2.0, max_decel=4.5)


def test_accelerates_within_the_limit_and_reaches_the_command():
    m = Motion(s=0.0, v=0.0)
    speeds = []
    for _ in range(60):
        m = step(m, 10.0, 0.1, LIMITS)
        speeds.append(m.v)
    assert speeds[0] == pytest.approx(0.2) and speeds[9] == pytest.approx(2.0)
    assert max(np.diff([0.0, *speeds])) <= 0.2 + 1e-12
    assert speeds[-1] == pytest.approx(10.0)
    # s is the integral of v: 0.5 * a * t² over the 5 s of acceleration, then 10 m/s
    assert m.s == pytest.approx(0.5 * 2.0 * 5.0**2 + 10.0 * 1.0)


def test_brakes_within_the_limit_stops_and_never_goes_backwards():
    m = Motion(s=0.0, v=9.0)
    for _ in range(30):
        m = step(m, 0.0, 0.1, LIMITS)
        assert m.v >= 0.0
    assert m.v == 0.0 and m.s == pytest.approx(9.0**2 / (2 * 4.5))  # stopped where braking ends
    assert step(m, 0.0, 0.1, LIMITS) == Motion(s=m.s, v=0.0, a=0.0)


def test_jerk_limits_the_change_of_acceleration():
    jerky = Limits(max_accel=2.0, max_decel=4.5, max_jerk=5.0)
    m = step(Motion(s=0.0, v=0.0), 10.0, 0.1, jerky)
    assert m.a == pytest.approx(0.5)
    m = step(m, 10.0, 0.1, jerky)
    assert m.a == pytest.approx(1.0)


def test_poses_along_a_centreline_and_projection_onto_it():
    line = Centreline(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
    assert line.length == pytest.approx(20.0)
    assert line.pose_at(5.0) == pytest.approx((5.0, 0.0, 0.0))
    assert line.pose_at(15.0) == pytest.approx((10.0, 5.0, math.pi / 2))
    assert line.pose_at(-3.0) == pytest.approx((0.0, 0.0, 0.0))
    assert line.pose_at(99.0)[:2] == pytest.approx((10.0, 10.0))
    assert line.project(12.0, 4.0) == pytest.approx((14.0, 2.0))
    with pytest.raises(ValueError, match="needs"):
        Centreline(np.array([[0.0, 0.0]]))
