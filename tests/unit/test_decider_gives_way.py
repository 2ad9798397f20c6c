"""Agents that give way to ego at a line of their own stand there in the collision check."""

import numpy as np
import pytest

from giveway.runtime.params import load_params
from giveway.schemas.v1 import GivingWay, Pose, StopLine, TrackedObject
from giveway.services.yield_decider import core, gives_way, reference
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.testing import decider_scenes as scenes

P = load_params(DeciderParams, DEFAULT_PARAMS)
OFF = DeciderParams.model_validate({**P.model_dump(), "own_line_give_way": False})


def _decide(impl, sc, params=P):
    d, _ = impl.decide(sc.inputs(), DeciderState(), params, scenes.STAMP)
    return d.decision


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_car_coming_to_a_later_entry_of_the_roundabout_gives_way_to_ego_driving_round(impl):
    """Ego enters the ring from the south; a car on the east entry would reach the ring just
    as ego passes. Its line gives the ring lane ego drives on priority over its link, and it
    can still stop there: it stands at its line and ego goes. Taken as predicted (the rule
    off), or where its line gives way to another lane only, ego yields to it."""
    sc = scenes.roundabout_later_entry(agent_x=50.0)
    held = _decide(impl, sc)
    assert held.kind == "clear" and held.omitted == {"no_intersection": 1}
    # named with its line and what stopping there takes: 8²/(2·28.75 m) (front 47.75 m, line 19 m)
    assert held.giving_way == [GivingWay(track_id=20, stop_line="sl_entry_e", modes=[0], deceleration=64.0 / 57.5)]
    as_predicted = _decide(impl, sc, OFF)
    assert as_predicted.kind == "yield" and as_predicted.yield_to == [20] and as_predicted.giving_way == []
    other = _decide(impl, scenes.roundabout_later_entry(agent_x=50.0, priority=("ring_c",)))
    assert other.kind == "yield" and other.yield_to == [20] and other.giving_way == []


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_car_too_close_to_stop_at_its_line_keeps_its_path(impl):
    """At 8 m/s with 8.75 m left to its line it would need 3.7 m/s² to stop: it is checked as
    predicted (here it passes ahead of ego, no conflict), not taken to stand."""
    d = _decide(impl, scenes.roundabout_later_entry(agent_x=30.0))
    assert [(a.track_id, a.verdict) for a in d.agents] == [(20, "no_conflict")] and d.giving_way == []


def _line(**kw) -> StopLine:
    base = dict(id="sl", lane="in", pose=Pose(x=0.0, y=0.0, yaw=0.0), kind="yield", source="test")
    return StopLine(**{**base, **kw})


def _car(x: float, v: float) -> TrackedObject:
    return TrackedObject(track_id=1, x=x, y=0.0, yaw=0.0, v=v, length=4.0, width=1.8)


def test_can_stop_at_its_line_braking_at_most_the_expected_deceleration():
    line = _line()

    def can_stop(car: TrackedObject) -> bool:
        return gives_way.stopping_deceleration(line, car, P) <= P.stop_expected_deceleration

    # front 2 m behind the centre: at 10 m/s the front needs 100 / (2·3) = 16.7 m
    assert can_stop(_car(-19.0, 10.0))
    assert not can_stop(_car(-18.0, 10.0))
    assert not can_stop(_car(-1.0, 3.0))  # front past the line, moving
    assert can_stop(_car(-0.5, 0.0))  # standing 1.5 m past: at its line
    assert not can_stop(_car(1.0, 0.0))  # standing 3 m past: through it
    assert gives_way.stopping_deceleration(line, _car(-22.0, 10.0), P) == pytest.approx(2.5)
    assert gives_way.stopping_deceleration(line, _car(-0.5, 0.0), P) == 0.0


def test_the_line_a_mode_gives_way_at_is_its_first_give_way_line_and_only_where_ego_has_priority():
    lines = {"in": _line(right_of_way_lanes=["ring"], right_of_way_by_link={"j_l": ["ring", "opp"], "j_s": ["main"]})}
    ego = frozenset({"ring", "out"})
    assert gives_way.line_giving_way(["in", "j_l", "x"], lines=lines, ego_lanes=ego, over_ego=None) is lines["in"]
    # the straight link gives way to the main road only, which ego is not on
    assert gives_way.line_giving_way(["in", "j_s", "x"], lines=lines, ego_lanes=ego, over_ego=None) is None
    # a lane with priority over ego's own link never gives way to ego
    assert gives_way.line_giving_way(["in", "j_l"], lines=lines, ego_lanes=ego, over_ego=frozenset({"in"})) is None
    # a link the line does not bind (yield_links) passes the line freely
    bound = {"in": _line(right_of_way_lanes=["ring"], yield_links=["j_l"])}
    assert gives_way.line_giving_way(["in", "j_s", "ring"], lines=bound, ego_lanes=ego, over_ego=None) is None
    # the mode's lanes end at the line (no link known), or the map names no priority lanes
    assert gives_way.line_giving_way(["in"], lines=lines, ego_lanes=ego, over_ego=None) is None
    assert gives_way.line_giving_way(["in", "j_l"], lines={"in": _line()}, ego_lanes=ego, over_ego=None) is None


def test_a_held_mode_stands_at_its_line_from_where_its_front_would_pass_it():
    t = np.arange(0.0, 4.01, 0.5)
    pts = np.column_stack((t, -12.0 + 5.0 * t, np.zeros_like(t), np.zeros_like(t), np.full_like(t, 5.0)))
    held = gives_way.held_at_line(pts, _line(), 4.0, P)
    # the front (2 m ahead of the centre) passes x = 0 after the point at x = -2 (t = 2)
    np.testing.assert_array_equal(held[:5], pts[:5])
    assert np.all(held[5:, 1] == -2.0) and np.all(held[5:, 4] == 0.0)
    np.testing.assert_array_equal(held[:, 0], t)
    # a mode that never reaches its line, or passes far to the side of it, is unchanged
    np.testing.assert_array_equal(gives_way.held_at_line(pts[:3], _line(), 4.0, P), pts[:3])
    side = pts.copy()
    side[:, 2] = 6.0
    np.testing.assert_array_equal(gives_way.held_at_line(side, _line(), 4.0, P), side)


def test_a_slow_agents_stop_mode_is_re_predicted_up_to_its_line_and_stands_there():
    """The slow-agent rule drives a queued car's modes at least at slow_agent_speed; its stop
    mode (lanes: the one ending at its line) stops with its front at that line instead of
    carrying on straight off the lane's end, across the ring; its forward mode goes on."""
    from giveway.services.yield_decider.map_index import MapIndex
    from giveway.services.yield_decider.reprediction import repredicted

    sc = scenes.roundabout_later_entry()
    entry = sc.path("entry_e")
    on = sc.path("entry_e", "j_e", "ring_b2", "exit_n")
    stand = [(t, 40.0, 0.0, 3.14159, 0.0) for t in (0.0, 1.0, 2.0)]
    sc.agents = [scenes.agent(20, 40.0, 0.0, 3.14159, 1.0, [
        scenes.mode("stop", 0.5, entry, stand), scenes.mode("forward", 0.5, on, stand),
    ], ["entry_e"])]
    inputs = sc.inputs()
    again = repredicted(inputs.predictions.objects, [True], MapIndex(inputs.lanes), P)
    stop = again[0, ("entry_e",), True]
    # the line is at x = 19, the front 2.25 m ahead of the centre: it stands at x = 21.25
    assert stop[:, 1].min() == pytest.approx(19.0 + 2.25) and stop[-1, 4] == 0.0
    assert np.all(np.diff(stop[:, 1]) <= 0.0) and np.all(stop[:, 2] == 0.0)
    forward = again[0, ("entry_e", "j_e", "ring_b2", "exit_n"), False]
    assert forward[-1, 2] > 20.0  # up the ring and out to the north
