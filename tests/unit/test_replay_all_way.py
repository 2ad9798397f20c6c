"""The referee at all-way stops: who had priority over ego by the order of arrival, and the
hand-made 4-way-stop map as lanelet2 loads it."""

import math

import numpy as np
import pytest

from giveway.replay import all_way, four_way_stop
from giveway.replay import params as replay_params
from giveway.replay.synth import Plan, drive
from giveway.replay.tracks import Recording
from giveway.services.map import MapParams, load_map

P = replay_params.load()
SOUTH = all_way.Approach("s", 1.75, -6.0, math.pi / 2)
EAST = all_way.Approach("e", 6.0, 1.75, math.pi)
WEST = all_way.Approach("w", -6.0, -1.75, 0.0)


def car(track_id: int, arm: int, *, t0: float, past: float | None, go: float = 30.0):
    """A car from ``arm`` straight across, standing with its front ``past`` [m] past its line
    (None: it never stops)."""
    plan = Plan(speed=8.0) if past is None else Plan(speed=8.0, stop_at=four_way_stop.stop_s(past), go_at=go, decel=2.0)
    return drive(four_way_stop.centreline(four_way_stop.route(arm, "straight")), plan, t0=t0, track_id=track_id)


def test_a_vehicle_stood_at_its_line_when_its_front_stood_near_it() -> None:
    t, through = all_way.stood_at(car(2, 1, t0=0.0, past=1.0), EAST, P)
    assert t == pytest.approx(9.0, abs=1.0) and through
    assert all_way.stood_at(car(2, 1, t0=0.0, past=-6.0), EAST, P)[0] is None  # 6 m short: queued
    assert all_way.stood_at(car(2, 1, t0=0.0, past=None), EAST, P) == (None, True)


@pytest.mark.parametrize(
    ("other", "t0", "past", "has_priority"),
    [
        ((1, EAST), 0.0, -0.5, True),  # stood 2 s before ego
        ((1, EAST), 4.0, -0.5, False),  # stood 2 s after ego
        ((1, EAST), 2.0, -0.5, True),  # with ego, on its right
        ((3, WEST), 2.0, -0.5, False),  # with ego, on its left
        ((1, EAST), 0.0, None, True),  # through its line without a stop
    ],
)
def test_priority_goes_by_the_order_of_arrival_ties_to_the_right(other, t0, past, has_priority) -> None:
    ego = car(1, 0, t0=2.0, past=-0.5)
    (arm, line) = other
    rec = Recording("t", {1: ego, 2: car(2, arm, t0=t0, past=past)})
    got = all_way.turn_priority(ego=ego, own=SOUTH, others=(EAST, WEST), recording=rec, params=P)
    assert got == ({2} if has_priority else set())


def test_the_hand_made_map_loads_with_four_all_way_stop_lines_and_turns(tmp_path) -> None:
    ids = four_way_stop.build_map(tmp_path / "m.osm")
    model = load_map(tmp_path / "m.osm", MapParams(lanelet2_origin=four_way_stop.ORIGIN))
    lines = {s.lane: s for s in model.stop_lines}
    assert {s.kind for s in lines.values()} == {"all_way_stop"}
    assert set(lines) == {str(ids[f"in_{k}"]) for k in range(4)}
    assert lines[str(ids["in_0"])].pose[:2] == pytest.approx((1.75, -6.0), abs=0.05)
    south = model.lanes[str(ids["in_0"])]
    assert set(south.successors) == {str(ids[f"0_{t}"]) for t in ("straight", "left", "right")}
    # no tags in the file: the junction lanes are the lanelets that overlap others
    junction = {lid for lid, lane in model.lanes.items() if lane.is_junction}
    assert junction == {str(ids[f"{k}_{t}"]) for k in range(4) for t in ("straight", "left", "right")}
    path = four_way_stop.centreline(four_way_stop.route(0, "left"))
    assert np.hypot(*(path[-1] - (-66.0, 1.75))) < 0.01  # the left turn ends on the west arm's way out


def test_ego_auto_takes_every_vehicle_crossing_a_line_and_no_bicycle(tmp_path) -> None:
    from dataclasses import replace

    from giveway.replay.cli import _cases

    four_way_stop.build_map(tmp_path / "m.osm")
    lanes, stops = load_map(tmp_path / "m.osm", MapParams(lanelet2_origin=four_way_stop.ORIGIN)).to_messages()
    rec = four_way_stop.recording()
    assert [c.track.track_id for c in _cases(rec, lanes, stops, P, "auto")] == [1, 2, 3, 4]
    rec.tracks[2] = replace(rec.tracks[2], object_class="bicycle")
    assert [c.track.track_id for c in _cases(rec, lanes, stops, P, "auto")] == [1, 3, 4]
