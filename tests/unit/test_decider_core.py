"""The yield decider's core on hand-built scenes: paper Figures 4 and 5, the give-way areas
of Figure 1, the overtaking complaint, and the switches beyond the paper."""

import math
from dataclasses import replace

import numpy as np
import pytest

from giveway.runtime.params import load_params
from giveway.schemas.v2 import MapRef, PredictedObjects
from giveway.services.yield_decider import core
from giveway.services.yield_decider.inputs import DeciderInputs, DeciderState
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.testing import decider_scenes as scenes

# these tests read every agent's filter from the decision
P = load_params(DeciderParams, DEFAULT_PARAMS, ["list_filtered_agents=true"])
NOW = scenes.STAMP


def decide(
    inputs: DeciderInputs,
    params: DeciderParams = P,
    state: DeciderState | None = None,
    now: float = NOW,
):
    return core.decide(inputs, state or DeciderState(), params, now)


def verdicts(decision) -> dict[int, str]:
    return {a.track_id: a.verdict for a in decision.decision.agents}


def agent(decision, track_id: int):
    return next(a for a in decision.decision.agents if a.track_id == track_id)


def with_params(**kw) -> DeciderParams:
    return DeciderParams.model_validate({**P.model_dump(), **kw})


def test_figure4_filters_a1_and_a2_and_yields_to_a3():
    d, _ = decide(scenes.figure4().inputs())
    assert d.decision.kind == "yield"
    assert d.decision.yield_to == [3]
    assert verdicts(d) == {1: "enters_before_stop_line", 2: "route_follower", 3: "collision"}
    a3 = agent(d, 3)
    assert a3.ttc is not None and a3.ttc < P.time_threshold
    assert a3.lateral_gap < 0 and a3.longitudinal_gap < 0  # inside the safety box (eq. 5)
    assert a3.mode_kind == "forward" and a3.probability == pytest.approx(0.7)
    # the decision copies the prediction's stamps
    assert d.stamp == NOW and d.source_stamp == NOW and d.source_seq == 7
    # from ego's front bumper: 29 m centre to line minus half of ego's 4.5 m
    assert d.decision.stop_line == "sl_0" and d.decision.distance_to_stop_line == pytest.approx(
        29.0 - 2.25, abs=0.01
    )


def test_figure4_leader_is_the_route_follower_ahead():
    d, _ = decide(scenes.figure4().inputs())
    assert d.leader is not None and d.leader.track_id == 2
    # A2 at y=-14, ego at y=-35: 21 m centre to centre minus two half lengths of 4.5 m
    assert d.leader.gap == pytest.approx(21.0 - 4.5, abs=0.01)
    assert d.leader.speed == pytest.approx(6.0)


def test_figure4_without_a3_is_clear():
    sc = scenes.figure4()
    sc.agents = sc.agents[:2]
    d, _ = decide(sc.inputs())
    assert d.decision.kind == "clear"
    assert verdicts(d) == {1: "enters_before_stop_line", 2: "route_follower"}


def test_figure5_collision_found_before_the_lanes_intersection_point():
    sc = scenes.figure4()
    sc.agents = [sc.agents[2]]
    d, _ = decide(sc.inputs())
    s_cross = sc.notes["s_cross"]
    conflict = agent(d, 3).conflict_arc_length
    # the boxes touch a few 1 m waypoints before the centrelines cross
    assert 2.0 < s_cross - conflict < 10.0
    # without safety margins the first conflict moves towards the crossing point
    tight = with_params(longitudinal_safety=0.0, lateral_safety=0.0)
    d_tight, _ = decide(sc.inputs(), tight)
    assert conflict < agent(d_tight, 3).conflict_arc_length < s_cross


def test_figure4_collision_needs_both_ttc_and_box():
    sc = scenes.figure4()
    sc.agents = [sc.agents[2]]
    d, _ = decide(
        sc.inputs(),
        with_params(time_threshold=0.01, lead_time_threshold=0.01, emergency_ttc=0.0),
    )
    assert d.decision.kind == "clear"
    assert agent(d, 3).verdict == "no_conflict" and agent(d, 3).ttc >= 0.01


def test_an_agent_crossing_well_before_ego_gets_there_is_no_collision():
    # Eq. 5's window made asymmetric: an agent at most time_threshold AFTER ego collides,
    # one more than lead_time_threshold BEFORE ego has left the box when ego arrives.
    from giveway.services.yield_decider import reference

    sc = scenes.figure4()
    a3 = sc.agents[2]
    symmetric = with_params(lead_time_threshold=P.time_threshold)  # eq. 5 as in the paper
    lead = 1.5
    asym = with_params(lead_time_threshold=lead)

    def verdict(fn, dt: float, params: DeciderParams):
        shift = np.array([dt, 0.0, 0.0, 0.0, 0.0])
        modes = [m.model_copy(update={"trajectory": m.trajectory + shift}) for m in a3.modes]
        sc.agents = [a3]
        inputs = sc.inputs()
        # shifted earlier, points fall before the stamp (t < 0), which the schema refuses: the
        # message is built unvalidated, in its v2 form (the core reads v2's agents as v3's)
        p = inputs.predictions
        shifted = PredictedObjects.model_construct(
            stamp=p.stamp, source_stamp=p.source_stamp, source_seq=p.source_seq, map=p.map,
            objects=[a3.model_copy(update={"modes": modes})],
        )
        return agent(fn(replace(inputs, predictions=shifted), DeciderState(), params, NOW)[0], 3)

    gone = []
    for dt in [k * 0.25 for k in range(-24, 25)]:
        c, r = verdict(core.decide, dt, asym), verdict(reference.decide, dt, asym)
        assert (c.verdict, c.ttc) == (r.verdict, pytest.approx(r.ttc)), dt
        sym = verdict(core.decide, dt, symmetric)
        if c.verdict == "collision":
            assert sym.verdict == "collision"
        elif sym.verdict == "collision":
            gone.append((dt, sym.ttc))
    # shifting the agent earlier (dt < 0) is what makes it pass before ego
    assert gone and all(dt < 0 for dt, _ in gone)
    assert all(ttc >= lead - 1e-9 for _, ttc in gone)


def test_roundabout_entry_yields_to_ring_traffic_and_cross_checks_the_map():
    d, _ = decide(scenes.roundabout().inputs())
    assert d.decision.kind == "yield" and d.decision.yield_to == [10]
    assert "on priority lanes [10]" in d.decision.reason


def test_roundabout_car_standing_in_the_ring_is_not_ignored():
    sc = scenes.roundabout(ring_agent_angle=math.radians(-110.0), ring_agent_speed=0.0)
    d, _ = decide(sc.inputs())
    assert d.decision.kind == "yield" and d.decision.yield_to == [10]
    # the authors' re-prediction of slow agents is what finds it
    d_off, _ = decide(sc.inputs(), with_params(slow_agent_threshold=0.0))
    assert d_off.decision.kind == "clear" and agent(d_off, 10).verdict == "no_intersection"


def test_t_junction_yields_to_main_road_traffic():
    d, _ = decide(scenes.t_junction().inputs())
    assert d.decision.kind == "yield" and d.decision.yield_to == [20]
    assert (
        agent(d, 21).verdict == "no_intersection"
    )  # too far to reach the junction within its horizon


def test_t_junction_far_crossing_car_has_no_conflict():
    sc = scenes.t_junction()
    sc.agents = [scenes.agent_on(21, sc.path("in_3", "j_3_s", "out_1"), (-60.0, -1.75), 8.0)]
    d, _ = decide(sc.inputs())
    assert d.decision.kind == "clear"
    a = agent(d, 21)
    assert a.verdict == "no_conflict" and a.ttc >= P.time_threshold


def test_unprotected_left_turn_against_oncoming_traffic():
    d, _ = decide(scenes.left_turn().inputs())
    assert d.decision.kind == "yield" and d.decision.yield_to == [30]
    far, _ = decide(scenes.left_turn(oncoming_y=75.0, oncoming_speed=8.0).inputs())
    assert far.decision.kind == "clear"


def test_highway_merge_yields_to_main_lane_traffic_not_mistaken_for_entering_early():
    d, _ = decide(scenes.highway_merge().inputs())
    assert (
        d.decision.kind == "yield"
        and d.decision.yield_to == [40]
        and "emergency" not in d.decision.reason
    )
    # the converging lanes meet ego's route geometrically before the line, but the
    # main lane is not one of ego's lanes before it: not "enters_before_stop_line"
    assert agent(d, 40).verdict == "collision"


def test_highway_car_already_past_the_merge_is_a_leader_not_a_reason_to_yield():
    d, _ = decide(scenes.highway_merge(main_x=30.0).inputs())
    assert d.decision.kind == "clear"
    assert d.decision.distance_to_stop_line > P.pass_judge_distance(12.0)  # not yet committed
    assert agent(d, 40).verdict == "route_follower"
    assert d.leader is not None and d.leader.track_id == 40


def test_overtaking_from_behind_does_not_stop_ego():
    d, _ = decide(scenes.overtaking().inputs())
    assert d.decision.kind == "clear"
    assert verdicts(d) == {50: "enters_before_stop_line", 51: "route_follower"}
    assert d.leader is None  # 51 trails ego


def test_stop_kinds_are_give_way_areas_and_traffic_lights_are_not():
    sc = scenes.figure4()
    sc.stop_lines = [scenes.stop_line("sl_0", sc.lanes["in_0"], kind="all_way_stop")]
    d, _ = decide(sc.inputs())
    assert d.decision.kind == "yield" and d.decision.stop_line_kind == "all_way_stop"
    sc.stop_lines = [scenes.stop_line("sl_0", sc.lanes["in_0"], kind="traffic_light")]
    d, _ = decide(sc.inputs())
    assert d.decision.kind == "no_yield_area"
    assert verdicts(d) == {2: "route_follower"}
    assert d.leader is not None and d.leader.track_id == 2


def test_planning_horizon_limits_discovery():
    d, _ = decide(scenes.figure4().inputs(), with_params(planning_horizon=20.0))
    assert d.decision.kind == "no_yield_area" and d.decision.horizon == 20.0


def test_area_stays_active_inside_the_junction_until_past_the_conflict_zone():
    sc = scenes.figure4()
    sc.agents = [sc.agents[2]]
    sc.ego = scenes.ego_at([sc.lanes["j_0_s"]], (1.75, -3.0), 5.0)
    params = with_params(pass_judge_enabled=False)
    d, _ = decide(sc.inputs(), params)
    assert d.decision.kind == "yield" and d.decision.distance_to_stop_line == pytest.approx(
        -3.0 - 2.25, abs=0.01
    )
    sc.ego = scenes.ego_at([sc.lanes["out_2"]], (1.75, 30.0), 5.0)
    d, _ = decide(sc.inputs(), params)
    assert d.decision.kind == "no_yield_area"


def test_hold_clear_hysteresis():
    sc = scenes.figure4()
    d1, s1 = decide(sc.inputs())
    assert d1.decision.kind == "yield" and not d1.decision.held
    sc.agents = sc.agents[:2]
    d2, s2 = decide(sc.inputs(NOW + 0.2), state=s1, now=NOW + 0.2)
    assert d2.decision.kind == "yield" and d2.decision.held and d2.decision.yield_to == [3]
    later = NOW + P.clear_hold_time + 0.01  # the hold runs from the last collision, at NOW
    sc.ego = sc.ego.model_copy(update={"stamp": later})
    d3, _ = decide(sc.inputs(later), state=s2, now=later)
    assert d3.decision.kind == "clear"
    off, _ = decide(
        sc.inputs(NOW + 0.2), params=with_params(hold_enabled=False), state=s1, now=NOW + 0.2
    )
    assert off.decision.kind == "clear"


def _emergency_past_the_pass_judge_line():
    """Figure 4 with ego's front 6 m before the line at 8 m/s: past the pass-judge line, but
    an emergency stop (8²/(2·6) = 5.3 m) still ends before it; then A3 arriving at the same
    time. The scene and the state after each decision."""
    sc = scenes.figure4()
    sc.ego = scenes.ego_at([sc.lanes["in_0"]], (1.75, -14.25), 8.0)
    sc.agents = sc.agents[:2]
    committed = decide(sc.inputs())
    sc.agents = [
        *sc.agents,
        scenes.agent_on(3, sc.path("in_3", "j_3_s", "out_1"), (-12.0, -1.75), 10.0),
    ]
    sc.ego = sc.ego.model_copy(update={"stamp": NOW + 0.1})
    emergency = decide(sc.inputs(NOW + 0.1), state=committed[1], now=NOW + 0.1)
    return sc, committed, emergency


def test_pass_judge_line_commits_but_emergency_still_yields():
    sc, (d, state), (e, after) = _emergency_past_the_pass_judge_line()
    assert d.decision.kind == "committed"
    assert d.decision.distance_to_stop_line == pytest.approx(6.0, abs=0.01)
    assert d.decision.pass_judge_distance == pytest.approx(P.pass_judge_distance(8.0))
    assert state.committed
    # A3: emergency, even though committed
    assert e.decision.kind == "yield" and "emergency" in e.decision.reason
    assert e.decision.min_ttc < P.emergency_ttc and after.committed and after.emergency_to == (3,)
    # switched off: the same approach without conflicts is simply clear
    sc.agents = sc.agents[:2]
    d, _ = decide(sc.inputs(), with_params(pass_judge_enabled=False))
    assert d.decision.kind == "clear"


def test_committed_ego_that_can_no_longer_stop_before_the_line_keeps_going():
    # Front 1.75 m before the line at 8 m/s: an emergency stop would end 3.6 m inside the
    # conflict area, blocking the traffic ego yields to. Committed, the way out is through.
    sc = scenes.figure4()
    sc.ego = scenes.ego_at([sc.lanes["in_0"]], (1.75, -10.0), 8.0)
    sc.agents = sc.agents[:2]
    d, state = decide(sc.inputs())
    assert d.decision.kind == "committed"
    sc.agents = [
        *sc.agents,
        scenes.agent_on(3, sc.path("in_3", "j_3_s", "out_1"), (-4.0, -1.75), 10.0),
    ]
    sc.ego = sc.ego.model_copy(update={"stamp": NOW + 0.1})
    d, state = decide(sc.inputs(NOW + 0.1), state=state, now=NOW + 0.1)
    assert d.decision.kind == "committed" and state.committed
    assert agent(d, 3).verdict == "collision"  # still reported


def test_front_inside_the_conflict_area_commits_even_after_a_yield():
    sc = scenes.figure4()
    d, state = decide(sc.inputs())
    assert d.decision.kind == "yield"
    sc.ego = scenes.ego_at([sc.lanes["in_0"]], (1.75, -7.0), 0.0)  # front 1.25 m past the line
    sc.ego = sc.ego.model_copy(update={"stamp": NOW + 0.1})
    d, after = decide(sc.inputs(NOW + 0.1), state=state, now=NOW + 0.1)
    assert d.decision.distance_to_stop_line == pytest.approx(-1.25, abs=0.01)
    assert d.decision.kind == "committed" and after.committed
    off, _ = decide(
        sc.inputs(NOW + 0.1), with_params(pass_judge_enabled=False), state=state, now=NOW + 0.1
    )
    assert off.decision.kind == "yield"


def test_pass_judge_never_overrides_a_yield_already_under_way():
    sc = scenes.figure4()
    d, state = decide(sc.inputs())
    assert d.decision.kind == "yield"
    sc.ego = scenes.ego_at([sc.lanes["in_0"]], (1.75, -10.0), 8.0)
    d, state = decide(sc.inputs(NOW + 0.1), state=state, now=NOW + 0.1)
    assert d.decision.kind == "yield" and not state.committed


@pytest.mark.parametrize("missing", ["ego", "route", "stop_lines", "lanes"])
def test_missing_input_fails_safe(missing: str):
    inputs = scenes.figure4().inputs()
    inputs = DeciderInputs(**{**inputs.__dict__, missing: None})
    d, _ = decide(inputs)
    assert d.decision.kind == "fail_safe"
    name = {
        "ego": "ego/state",
        "route": "ego/route",
        "stop_lines": "map/stop_lines",
        "lanes": "map/lanes",
    }[missing]
    assert d.decision.missing_inputs == [name] and name in d.decision.reason


def test_stale_ego_state_fails_safe_even_with_nothing_to_yield_to():
    sc = scenes.figure4()
    sc.agents = []
    sc.ego = sc.ego.model_copy(update={"stamp": NOW - 2.0})
    d, _ = decide(sc.inputs())
    assert d.decision.kind == "fail_safe" and d.decision.missing_inputs == ["ego/state"]
    assert "2.000 s" in d.decision.reason


@pytest.mark.parametrize(
    ("ref", "why"),
    [
        (None, "the predictions were made without a map"),
        (MapRef(map_id="scenes", content_hash="0123456789ab"), "on map scenes/0123456789ab, this decider has scenes/"),
        (MapRef(map_id="other", content_hash=scenes.HASH), "made on map other/"),
    ],
)
def test_predictions_not_made_on_the_deciders_map_fail_safe(ref, why):
    # Figure 4 yields to A3; the same agents predicted without the map are lane-less, at
    # constant velocity, and would cross nothing: a decision on them would say clear
    inputs = scenes.figure4().inputs()
    preds = inputs.predictions.model_copy(update={"map": ref})
    d, _ = decide(replace(inputs, predictions=preds))
    assert d.decision.kind == "fail_safe" and d.decision.missing_inputs == ["prediction/objects"]
    assert why in d.decision.reason


def test_a_route_on_lanes_the_map_lacks_fails_safe():
    """Ego's route of the next map, while this decider still has the last one (a map service
    just restarted on another network): no give-way line would be found on it, NoYieldArea
    would fail open."""
    inputs = scenes.figure4().inputs()
    assert decide(inputs)[0].decision.kind == "yield"
    renamed = [f"next_{lane}" for lane in inputs.route.lane_ids]
    route = inputs.route.model_copy(update={"lane_ids": renamed})
    d, _ = decide(replace(inputs, route=route))
    assert d.decision.kind == "fail_safe" and d.decision.missing_inputs == ["map/lanes"]
    assert "ego's route runs on lanes map scenes does not have (next_" in d.decision.reason


def test_a_route_beyond_the_planning_horizon_may_run_on_lanes_the_map_lacks():
    """A map sent in tiles need not hold the whole route: only the lanes from ego up to the
    planning horizon must be known."""
    inputs = scenes.figure4().inputs()
    r = inputs.route
    (x0, y0, _), (x1, y1, yaw) = r.waypoints[-2], r.waypoints[-1]
    ux, uy = (x1 - x0) / math.hypot(x1 - x0, y1 - y0), (y1 - y0) / math.hypot(x1 - x0, y1 - y0)
    along = (P.planning_horizon, P.planning_horizon, P.planning_horizon + 300.0)  # past ego's horizon
    longer = r.model_copy(update={
        "waypoints": [*r.waypoints, *((x1 + ux * d, y1 + uy * d, yaw) for d in along)],
        "lane_ids": [*r.lane_ids, "out_2", "next_tile", "next_tile"],
        "arc_length": [*r.arc_length, *(r.arc_length[-1] + d for d in along)],
    })
    d, _ = decide(replace(inputs, route=longer))
    assert d.decision.kind == "yield"


def test_stop_lines_of_another_map_fail_safe():
    inputs = scenes.figure4().inputs()
    other = inputs.stop_lines.model_copy(update={"map_id": "next"})
    d, _ = decide(replace(inputs, stop_lines=other))
    assert d.decision.kind == "fail_safe" and d.decision.missing_inputs == ["map/lanes"]
    assert "the stop lines are of map next/" in d.decision.reason


def test_no_agents_and_empty_predictions():
    inputs = scenes.figure4().inputs()
    empty = PredictedObjects(stamp=NOW, source_stamp=NOW, source_seq=1, objects=[], map=inputs.predictions.map)
    d, _ = decide(DeciderInputs(**{**inputs.__dict__, "predictions": empty}))
    assert d.decision.kind == "clear" and d.decision.agents == [] and d.leader is None


def test_every_agent_is_explained():
    inputs = scenes.crowded(60, seed=3).inputs()
    d, _ = decide(inputs)
    assert [a.track_id for a in d.decision.agents] == [
        o.object.track_id for o in inputs.predictions.objects
    ]
    for a in d.decision.agents:
        if a.verdict in ("collision", "no_conflict", "enters_before_stop_line"):
            assert a.mode_index is not None and a.probability is not None
        if a.verdict == "collision":
            assert a.ttc < P.time_threshold and a.lateral_gap < 0 and a.longitudinal_gap < 0


def test_pass_judge_does_not_commit_right_after_a_fail_safe():
    sc = scenes.figure4()
    sc.agents = sc.agents[:2]
    sc.ego = scenes.ego_at([sc.lanes["in_0"]], (1.75, -10.0), 8.0)
    inputs = sc.inputs()
    d, state = decide(DeciderInputs(**{**inputs.__dict__, "route": None}))
    assert d.decision.kind == "fail_safe" and state.last_kind == "fail_safe"
    # inputs back while ego brakes close to the line: no commitment on this cycle
    d, state = decide(inputs, state=state)
    assert d.decision.kind == "clear" and not state.committed


def test_a_line_that_only_binds_the_left_turn_does_not_stop_ego_going_straight():
    # SUMO-style main-road lane: only its left-turn link gives way (StopLine.yield_links).
    sc = scenes.left_turn()
    sc.stop_lines = [sc.stop_lines[0].model_copy(update={"yield_links": ["j_0_l"]})]
    turning, _ = decide(sc.inputs())
    assert turning.decision.kind == "yield" and turning.decision.yield_to == [30]
    sc.ego_route = ["in_0", "j_0_s", "out_2"]
    straight_on, _ = decide(sc.inputs())
    assert straight_on.decision.kind == "no_yield_area"


def test_after_an_emergency_yield_ego_that_can_stop_comfortably_again_yields_to_the_car_it_braked_for():
    sc, _, (_, state) = _emergency_past_the_pass_judge_line()
    # braked to 1 m/s, faster than committed_min_speed, 6 m before the line: the pass-judge
    # distance at 1 m/s is 0.7 m. A3, 65 m away, is a collision above emergency_ttc: committed,
    # ego would go for the car it braked for; it yields as any ego that can stop
    slow = scenes.ego_at([sc.lanes["in_0"]], (1.75, -14.25), 1.0)
    assert P.committed_min_speed < 1.0 and P.pass_judge_distance(1.0) < 6.0
    sc.ego = slow.model_copy(update={"stamp": NOW + 2.0})
    far = scenes.agent_on(3, sc.path("in_3", "j_3_s", "out_1"), (-65.0, -1.75), 10.0)
    sc.agents = [*sc.agents[:2], far]
    d, after = decide(sc.inputs(NOW + 2.0), state=state, now=NOW + 2.0)
    assert agent(d, 3).verdict == "collision" and agent(d, 3).ttc > P.emergency_ttc
    assert d.decision.kind == "yield" and "emergency" not in d.decision.reason
    assert after.committed  # the latch stays
    # without the emergency before it, the same ego stays committed and goes
    d, _ = decide(sc.inputs(NOW + 2.0), state=replace(state, emergency_to=()), now=NOW + 2.0)
    assert d.decision.kind == "committed"
    # and so it does where the collider is another car than the one it braked for
    other = scenes.agent_on(4, sc.path("in_3", "j_3_s", "out_1"), (-65.0, -1.75), 10.0)
    sc.agents = [*sc.agents[:2], other]
    d, _ = decide(sc.inputs(NOW + 2.0), state=state, now=NOW + 2.0)
    assert agent(d, 4).verdict == "collision" and d.decision.kind == "committed"


def test_committed_ego_that_stopped_before_the_line_can_wait_again():
    sc = scenes.figure4()
    sc.ego = scenes.ego_at([sc.lanes["in_0"]], (1.75, -14.25), 8.0)
    a3 = sc.agents[2]
    sc.agents = sc.agents[:2]
    d, state = decide(sc.inputs())
    assert d.decision.kind == "committed" and state.committed
    # stopped 1.75 m before the line (e.g. after an emergency stop); A3 coming
    sc.ego = scenes.ego_at([sc.lanes["in_0"]], (1.75, -10.0), 0.0)
    sc.ego = sc.ego.model_copy(update={"stamp": NOW + 5.0})
    sc.agents = [*sc.agents, a3]
    d, after = decide(sc.inputs(NOW + 5.0), state=state, now=NOW + 5.0)
    assert d.decision.kind == "yield" and "emergency" not in d.decision.reason
    assert after.committed  # the latch stays for when ego moves again
    moving = sc.ego.model_copy(update={"speed": P.committed_min_speed + 1.0})
    sc.ego = moving
    d, _ = decide(sc.inputs(NOW + 5.0), state=after, now=NOW + 5.0)
    assert d.decision.kind != "yield" or "emergency" in d.decision.reason
