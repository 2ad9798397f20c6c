"""All-way stops: vehicles go in the order they stopped at their lines, a tie to the one on
the right; one still coming that can stop waits its turn, one too fast to stop is yielded to.
Pure core, pipeline time passed in."""

import pytest

from giveway.runtime.params import load_params
from giveway.services.yield_decider import arrival, core
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.testing import decider_scenes as scenes

# these tests read every agent's filter from the decision
P = load_params(DeciderParams, DEFAULT_PARAMS, ["list_filtered_agents=true"])
T0 = scenes.STAMP
EAST, NORTH, WEST = 1, 2, 3


def run(cycles, params: DeciderParams = P):
    """Decide each (time, scene) in turn with the state carried; each decision and state."""
    state, out = DeciderState(), []
    for t, sc in cycles:
        d, state = core.decide(sc.inputs(stamp=t), state, params, t)
        out.append((d, state))
    return out


def scene(*, agents, ego_y: float = -8.5, ego_speed: float = 0.0, t: float = T0):
    sc = scenes.all_way_stop(ego_y=ego_y, ego_speed=ego_speed)
    sc.ego = sc.ego.model_copy(update={"stamp": t})
    sc.agents = [scenes.at_line(sc, *a[:2], **a[2]) if isinstance(a, tuple) else a for a in agents]
    return sc


def test_a_car_that_stopped_first_goes_first_and_the_reason_says_why() -> None:
    (_, s1), (d2, s2) = run([
        (T0, scene(agents=[(40, EAST, {})], ego_y=-20.0, ego_speed=4.0)),  # ego still coming
        (T0 + 2.0, scene(agents=[(40, EAST, {})], t=T0 + 2.0)),  # ego stopped at its line
    ])
    assert s1.arrivals.agents == ((40, T0),) and s1.arrivals.ego is None
    assert s2.arrivals.ego == T0 + 2.0
    assert d2.decision.kind == "yield" and d2.decision.yield_to == [40]
    assert "all-way stop: 40 stopped 2.0 s before ego" in d2.decision.reason


def test_a_car_that_stopped_after_ego_waits_for_ego() -> None:
    (_, _), (d2, s2) = run([
        (T0, scene(agents=[(40, EAST, {"back": 20.0, "speed": 3.0})])),  # ego stopped, 40 coming
        (T0 + 2.0, scene(agents=[(40, EAST, {})], t=T0 + 2.0)),  # 40 has stopped now
    ])
    assert s2.arrivals.ego == T0 and s2.arrivals.agents == ((40, T0 + 2.0),)
    assert d2.decision.kind == "clear", d2.decision


def test_without_the_order_the_car_that_stopped_first_would_be_taken_to_keep_waiting() -> None:
    """The plain rule (a slow car at its own give-way line keeps waiting) on the same scene:
    what the order changes."""
    sc = scene(agents=[(40, EAST, {})])
    for k in range(4):
        sc.stop_lines[k] = sc.stop_lines[k].model_copy(update={"kind": "stop"})
    d, _ = core.decide(sc.inputs(), DeciderState(), P, T0)
    assert d.decision.kind == "clear"


@pytest.mark.parametrize(("arm", "kind"), [(EAST, "yield"), (NORTH, "clear"), (WEST, "clear")])
def test_a_tie_goes_to_the_car_on_the_right_and_ego_goes_before_the_others(arm, kind) -> None:
    # the oncoming car turns left across ego's way; the others go straight across it
    [(d, s)] = run([(T0, scene(agents=[(40, arm, {"turn": "l" if arm == NORTH else "s"})]))])
    assert s.arrivals.ego == T0 and s.arrivals.agents == ((40, T0),)
    assert d.decision.kind == kind, d.decision
    if kind == "yield":
        assert "stopped with ego" in d.decision.reason


def test_a_car_still_coming_that_can_stop_waits_its_turn_once_ego_has_stopped() -> None:
    coming = (40, EAST, {"back": 30.0, "speed": 8.0})  # 1.2 m/s² stops it at its line
    [(d, _)] = run([(T0, scene(agents=[coming]))])
    assert d.decision.kind == "clear", d.decision
    # ego not yet stopped at its line: the same car is checked as any other
    [(d, _)] = run([(T0, scene(agents=[coming], ego_y=-30.0, ego_speed=6.0))])
    assert {a.track_id: a.verdict for a in d.decision.agents}[40] != "no_intersection"


def test_a_car_too_fast_to_stop_at_its_line_is_yielded_to_never_raced() -> None:
    [(d, _)] = run([(T0, scene(agents=[(40, EAST, {"back": 10.0, "speed": 11.0})]))])  # 8 m/s² to stop
    assert d.decision.kind == "yield" and d.decision.yield_to == [40]
    assert "too fast to stop at its line" in d.decision.reason


def test_a_car_standing_past_its_line_is_at_it_and_so_is_ego() -> None:
    # 40's front 1.25 m past its line (its centre 1 m before it), ego's front 1.2 m past its own
    (_, _), (d, s) = run([
        (T0, scene(agents=[(40, EAST, {"back": 1.0})], ego_y=-20.0, ego_speed=4.0)),
        (T0 + 2.0, scene(agents=[(40, EAST, {"back": 1.0})], ego_y=-7.05, t=T0 + 2.0)),
    ])
    assert s.arrivals.agents == ((40, T0),) and s.arrivals.ego == T0 + 2.0
    assert d.decision.kind == "yield" and d.decision.distance_to_stop_line == pytest.approx(-1.2, abs=0.01)


def test_at_a_yield_line_ego_past_it_is_committed_as_before() -> None:
    sc = scene(agents=[(40, EAST, {})], ego_y=-7.05)
    for k in range(4):
        sc.stop_lines[k] = sc.stop_lines[k].model_copy(update={"kind": "yield"})
    d, _ = core.decide(sc.inputs(), DeciderState(), P, T0)
    assert d.decision.kind == "committed"


def test_sides_and_turn_texts() -> None:
    sc = scenes.all_way_stop()
    south, east, north, west = sc.stop_lines
    assert arrival.side_of(south, east) == "on ego's right"
    assert arrival.side_of(south, west) == "left"
    assert arrival.side_of(south, north) == "oncoming"
    assert arrival.front_past(south, 1.75, -8.5, 4.5) == pytest.approx(-0.25)
    lines = scenes.StopLines(map_id="m", content_hash="h" * 8, stop_lines=sc.stop_lines)
    assert set(arrival.junction_lines(south, lines, P)) == {"in_1", "in_2", "in_3"}


def test_a_new_line_starts_a_new_book() -> None:
    state = DeciderState(stop_line="other", arrivals=arrival.Arrivals(ego=1.0, agents=((5, 1.0),)))
    _, s = core.decide(scene(agents=[]).inputs(), state, P, T0)
    assert s.arrivals.ego == T0 and s.arrivals.agents == ()


def test_a_car_with_the_turn_that_does_not_take_it_is_waited_for_only_so_long() -> None:
    cycles = [(T0, scene(agents=[(40, EAST, {})], ego_y=-20.0, ego_speed=4.0))]
    cycles += [(T0 + t, scene(agents=[(40, EAST, {})], t=T0 + t)) for t in (2.0, 2.0 + P.turn_wait_limit + 0.5)]
    (_, _), (d_early, _), (d_late, _) = run(cycles)
    assert d_early.decision.kind == "yield"
    assert d_late.decision.kind == "clear", d_late.decision


def test_a_car_moving_off_its_line_after_its_stop_is_going_and_stays_in_the_book() -> None:
    (_, _), (d, s) = run([
        (T0, scene(agents=[(40, EAST, {})])),
        (T0 + 1.0, scene(agents=[(40, EAST, {"back": 1.5, "speed": 2.0})], t=T0 + 1.0)),
    ])
    assert s.arrivals.agents == ((40, T0),)
    ego_line = scenes.all_way_stop().stop_lines[0]
    lines = arrival.junction_lines(ego_line, scene(agents=[]).inputs().stop_lines, P)
    moving = scene(agents=[(40, EAST, {"back": 1.5, "speed": 2.0})]).agents
    turn = arrival.turns(s.arrivals, ego_line=ego_line, lines=lines, objects=moving, params=P, now=T0 + 1.1)[0][0]
    assert turn.turn == "going"


@pytest.mark.parametrize(("speed", "turn"), [(3.0, "violator"), (2.0, "approaching")])
def test_a_car_over_its_line_never_seen_to_stop_is_a_violator_unless_it_can_still_stop_nearby(speed, turn) -> None:
    # front 0.75 m over its line: 1.25 m of room to stop within standing_past_line
    sc = scene(agents=[(40, EAST, {"back": 1.5, "speed": speed})])
    lines = arrival.junction_lines(sc.stop_lines[0], sc.inputs().stop_lines, P)
    [got], _ = arrival.turns(
        arrival.Arrivals(ego=T0), ego_line=sc.stop_lines[0], lines=lines, objects=sc.agents, params=P, now=T0
    )
    assert got.turn == turn, got


def test_a_car_standing_past_its_line_on_the_lane_after_it_is_still_at_its_line() -> None:
    sc = scene(agents=[(40, EAST, {"back": 1.25})])  # front 1.0 m past its line
    sc.agents[0] = sc.agents[0].model_copy(update={"lane_ids": ["j_1_s"]})  # matched to the junction lane
    lines = arrival.junction_lines(sc.stop_lines[0], sc.inputs().stop_lines, P, lanes=sc.lanes)
    assert lines["j_1_s"].lane == "in_1" and lines["in_1"].lane == "in_1"
    [got], book = arrival.turns(
        arrival.Arrivals(), ego_line=sc.stop_lines[0], lines=lines, objects=sc.agents, params=P, now=T0
    )
    assert got.turn == "first" and book.agents == ((40, T0),)
