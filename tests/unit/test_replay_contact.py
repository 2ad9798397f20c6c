"""Contacts of the replay referee: box overlap, the collision kinds and who is at fault,
occupancy of a conflict point and post-encroachment time, where two paths cross."""

import math

import numpy as np
import pytest

from giveway.replay.contact import AT_FAULT, Box, classify, occupancy, overlap, path_crossing, post_encroachment_time

EGO = Box(x=0.0, y=0.0, yaw=0.0, length=4.5, width=1.8, speed=5.0)


@pytest.mark.parametrize(
    ("other", "expected"),
    [
        (Box(4.0, 0.0, 0.0, 4.5, 1.8), True),  # bumpers overlap by 0.5 m
        (Box(4.6, 0.0, 0.0, 4.5, 1.8), False),  # 0.1 m apart
        (Box(0.0, 1.7, 0.0, 4.5, 1.8), True),  # side by side, 0.1 m overlap
        (Box(0.0, 1.9, 0.0, 4.5, 1.8), False),
        # rotated 45° near ego's front-left corner: the axis-aligned boxes of the two would
        # overlap, the oriented ones do not
        (Box(3.7, 2.2, math.pi / 4, 2.0, 1.0), False),
        (Box(2.9, 1.2, math.pi / 4, 2.0, 1.0), True),
    ],
)
def test_oriented_boxes_overlap(other, expected):
    assert overlap(EGO, other) is expected and overlap(other, EGO) is expected


@pytest.mark.parametrize(
    ("ego_speed", "other", "kind"),
    [
        (0.0, Box(-4.0, 0.0, 0.0, 4.5, 1.8, speed=3.0), "stopped_ego"),  # hit while standing
        (5.0, Box(4.0, 0.0, 0.0, 4.5, 1.8, speed=0.0), "stopped_track"),  # into a standing car
        (5.0, Box(-4.0, 0.2, 0.0, 4.5, 1.8, speed=8.0), "active_rear"),  # rear-ended
        (5.0, Box(3.0, 0.0, math.pi / 2, 4.5, 1.8, speed=8.0), "active_front"),  # ego into a crossing car's side
        (5.0, Box(0.5, 2.5, -math.pi / 2, 4.5, 1.8, speed=8.0), "active_lateral"),  # a crossing car into ego's side
    ],
)
def test_collision_kinds_and_fault(ego_speed, other, kind):
    ego = Box(0.0, 0.0, 0.0, 4.5, 1.8, speed=ego_speed)
    assert overlap(ego, other)
    assert classify(ego, other) == kind
    assert AT_FAULT[kind] is (kind not in ("stopped_ego", "active_rear"))


def test_occupancy_of_a_conflict_point_and_pet():
    t = np.arange(0.0, 10.01, 0.1)
    ego_s, other_s = 2.0 * t, 10.0 * t  # ego at 2 m/s, the other at 10 m/s
    ego = occupancy(t, ego_s, at=10.0, half=3.0)
    other = occupancy(t, other_s, at=50.0, half=3.0)
    assert ego == pytest.approx((3.5, 6.5)) and other == pytest.approx((4.7, 5.3))
    assert post_encroachment_time(ego, other) == pytest.approx(4.7 - 6.5)  # both there at once
    later = occupancy(t, other_s, at=80.0, half=3.0)
    assert post_encroachment_time(ego, later) == pytest.approx(7.7 - 6.5)
    assert post_encroachment_time(later, ego) == pytest.approx(7.7 - 6.5)
    assert occupancy(t, ego_s, at=30.0, half=3.0) is None  # never gets there


def test_where_two_paths_cross():
    a = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    b = np.array([[15.0, -5.0], [15.0, 5.0]])
    assert path_crossing(a, b) == pytest.approx((15.0, 5.0))
    assert path_crossing(a, np.array([[0.0, 1.0], [20.0, 1.0]])) is None
