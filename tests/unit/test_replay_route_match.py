"""A recorded track matched onto the map's lanes: the lanes it drove, connected through the
lane graph, with states off the map left out and headings telling lanes apart."""

import math

import numpy as np

from giveway.replay.route_match import match_route
from giveway.schemas.v1 import Lane, MapLanes


def _lane(lid, pts, successors=()):
    wps = []
    for k, (x, y) in enumerate(pts):
        nx, ny = pts[min(k + 1, len(pts) - 1)]
        px, py = pts[max(k - 1, 0)]
        wps.append((x, y, math.atan2(ny - py, nx - px)))
    return Lane(id=lid, waypoints=wps, successors=list(successors), speed_limit=13.9, width=3.5)


ARC = [(50.0 + 10.0 * math.sin(a), 10.0 - 10.0 * math.cos(a)) for a in np.linspace(0.0, math.pi / 2, 8)]
MAP = MapLanes(
    map_id="t",
    content_hash="0123456789",
    lanes=[
        _lane("in", [(0.0, 0.0), (50.0, 0.0)], ["left", "straight"]),
        _lane("straight", [(50.0, 0.0), (100.0, 0.0)]),
        _lane("left", [*ARC, (60.0, 50.0)]),
        _lane("opposite", [(100.0, 3.5), (0.0, 3.5)]),
    ],
)


def _track(points):
    xy = np.array(points, dtype=float)
    d = np.diff(xy, axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    return xy, np.concatenate([yaw, yaw[-1:]])


def test_a_left_turn_is_matched_through_the_junction():
    pts = [(x, 0.3) for x in np.arange(-20.0, 50.0, 1.5)]  # starts 20 m before the map
    pts += [(50.0 + 10.0 * math.sin(a), 10.0 - 10.0 * math.cos(a) + 0.2) for a in np.linspace(0.1, 1.5, 10)]
    pts += [(60.2, y) for y in np.arange(12.0, 40.0, 1.5)]
    m = match_route(*_track(pts), MAP)
    assert m.lanes == ["in", "left"]
    assert m.matched == len(pts) - 12  # the 12 states more than 2.5 m before the map are off it
    assert m.mean_distance < 0.5


def test_straight_on_and_the_opposite_direction_are_told_apart_by_heading():
    assert match_route(*_track([(x, 1.2) for x in np.arange(5.0, 95.0, 1.0)]), MAP).lanes == ["in", "straight"]
    # 2.3 m from "in" too, but heading west
    assert match_route(*_track([(x, 2.3) for x in np.arange(95.0, 5.0, -1.0)]), MAP).lanes == ["opposite"]


def test_states_between_lanes_far_apart_pass_the_lanes_between():
    # sampled so sparsely that no state lies on "in" after x = 45: the route still connects
    m = match_route(*_track([(40.0, 0.0), (45.0, 0.0), (70.0, 0.0), (90.0, 0.0)]), MAP)
    assert m.lanes == ["in", "straight"]


def test_a_track_off_the_map_has_no_route():
    assert match_route(*_track([(x, 30.0) for x in np.arange(0.0, 40.0, 1.0)]), MAP) is None
