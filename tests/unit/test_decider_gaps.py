"""Ego's time costs from its kinematics, and the crossing versus following time windows."""

import math

import numpy as np
import pytest

from giveway.runtime.params import load_params
from giveway.services.yield_decider import core, reference
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.memo import DeciderMemo
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.services.yield_decider.route_frame import ego_on_route
from giveway.services.yield_decider.timing import arrival_times, start_delay
from giveway.testing import decider_scenes as scenes

P = load_params(DeciderParams, DEFAULT_PARAMS)


def with_params(**kw) -> DeciderParams:
    return DeciderParams.model_validate({**P.model_dump(), **kw})


def _arrivals(speed: float, params: DeciderParams = P):
    sc = scenes.highway_merge()
    inputs = sc.inputs()
    ego = inputs.ego.model_copy(update={"speed": speed})
    memo = DeciderMemo()
    frame = memo.route_frame(inputs.route, params)
    s_ego, _ = ego_on_route(frame, ego)
    lanes = memo.map_index(inputs.lanes).lanes
    t, _ = arrival_times(frame, s_ego=s_ego, speed=speed, s_end=s_ego + 60.0, lanes=lanes, params=params)
    return frame, s_ego, t


def test_a_standing_ego_reaches_a_waypoint_as_it_accelerates():
    params = with_params(ego_acceleration=1.5, ego_max_speed=30.0)
    frame, s_ego, t = _arrivals(0.0, params)
    ahead = (frame.s > s_ego + 1.0) & (frame.s < s_ego + 40.0)
    d = frame.s[ahead] - s_ego
    # d = a t² / 2 while below every limit (ramp 22.2 m/s is reached only after 164 m)
    np.testing.assert_allclose(t[ahead], np.sqrt(2.0 * d / 1.5), rtol=1e-3)
    assert np.all(np.isinf(t[frame.s < s_ego - 1e-9]))  # behind ego: never
    assert np.all(np.isinf(t[frame.s > s_ego + 62.0]))  # beyond the area: not needed


def test_ego_at_its_top_speed_keeps_it_and_the_lane_limit_caps_it():
    frame, s_ego, t = _arrivals(P.ego_max_speed)
    ahead = (frame.s > s_ego + 1.0) & (frame.s < s_ego + 40.0)
    np.testing.assert_allclose(t[ahead], (frame.s[ahead] - s_ego) / P.ego_max_speed, rtol=1e-3)
    # a faster ego brakes comfortably towards its top speed (from 25 to 20 m/s takes 45 m)
    _, _, t_fast = _arrivals(25.0, with_params(ego_max_speed=20.0))
    d = frame.s[ahead] - s_ego
    braking = (25.0 - np.sqrt(25.0**2 - 2.0 * P.comfort_deceleration * d)) / P.comfort_deceleration
    np.testing.assert_allclose(t_fast[ahead], braking, rtol=2e-3)


def test_the_kinematic_time_is_earlier_than_a_floor_speed_far_away_and_later_near():
    params = with_params(ego_acceleration=1.0, ego_max_speed=30.0)
    frame, s_ego, t = _arrivals(0.0, params)
    k_near = int(np.searchsorted(frame.s, s_ego + 2.0))
    k_far = int(np.searchsorted(frame.s, s_ego + 30.0))
    # the old floor of 3 m/s: 0.67 s to 2 m and 10 s to 30 m; from a stop at 1 m/s² 2 s and 7.7 s
    assert t[k_near] > (frame.s[k_near] - s_ego) / 3.0
    assert t[k_far] < (frame.s[k_far] - s_ego) / 3.0
    assert t[k_far] == pytest.approx(math.sqrt(2.0 * (frame.s[k_far] - s_ego)), rel=1e-3)


def _kinds(impl, inputs, track: int, **kw) -> dict[tuple[float, float], bool]:
    """Whether ``track`` is yielded to, by (following thresholds, both sides; crossing thresholds)."""
    out = {}
    for follow in (0.2, 6.0):
        for crossing in (0.2, 6.0):
            params = with_params(
                follow_time_threshold=follow,
                follow_lead_time_threshold=follow,
                time_threshold=crossing,
                lead_time_threshold=crossing,
                emergency_ttc=0.1,
                **kw,
            )
            d, _ = impl.decide(inputs, DeciderState(), params, scenes.STAMP)
            out[follow, crossing] = track in getattr(d.decision, "yield_to", [])
    return out


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_merging_car_is_judged_by_the_following_window(impl):
    """The main-road car drives ego's way where the ramp joins (least gap 0.75 s): only
    follow_time_threshold (and the closing term, small with a hard-braking follower)
    decides, whatever the crossing thresholds are."""
    # ego keeps the 12 m/s it has in the scene
    merge = scenes.highway_merge(main_x=-140.0).inputs()
    kinds = _kinds(impl, merge, 40, follower_deceleration=10.0, ego_max_speed=12.0)
    assert kinds == {(0.2, 0.2): False, (0.2, 6.0): False, (6.0, 0.2): True, (6.0, 6.0): True}


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_car_that_merges_first_is_judged_by_the_window_before_ego(impl):
    """The main-road car abreast of ego, 9.5 m ahead of it, gets into the merge 0.88 s before
    ego and pulls away: follow_lead_time_threshold decides, follow_time_threshold (after ego)
    has no say."""
    inputs = scenes.highway_merge(main_x=-30.0).inputs()
    yielded = {}
    for after in (0.2, 6.0):
        for before in (0.2, 6.0):
            params = with_params(
                follow_time_threshold=after, follow_lead_time_threshold=before, time_threshold=0.2,
                lead_time_threshold=0.2, emergency_ttc=0.1, follower_deceleration=10.0, ego_max_speed=12.0,
            )
            d, _ = impl.decide(inputs, DeciderState(), params, scenes.STAMP)
            yielded[after, before] = 40 in getattr(d.decision, "yield_to", [])
    assert yielded == {(0.2, 0.2): False, (6.0, 0.2): False, (0.2, 6.0): True, (6.0, 6.0): True}


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_faster_car_behind_ego_needs_a_longer_gap_the_gentler_it_may_brake(impl):
    """The main-road car at 25 m/s comes 0.75 s after ego, which merges at 12 m/s: to keep
    its distance it must shed 13 m/s. Braking at 10 m/s² that costs it 0.34 s of gap (no
    yield with a 0.2 s following window); at 1 m/s² 3.4 s (yield)."""
    inputs = scenes.highway_merge(main_x=-140.0).inputs()
    yielded = {}
    for decel in (1.0, 10.0):
        params = with_params(
            follow_time_threshold=0.2, time_threshold=0.2, lead_time_threshold=0.2,
            emergency_ttc=0.1, follower_deceleration=decel, ego_max_speed=12.0,
        )
        d, _ = impl.decide(inputs, DeciderState(), params, scenes.STAMP)
        yielded[decel] = 40 in getattr(d.decision, "yield_to", [])
    assert yielded == {1.0: True, 10.0: False}


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_yielding_ego_is_judged_starting_after_the_fsm_hold(impl):
    """The main-road car comes 0.75 s after ego going now (see above): outside a 0.2 s
    following window. An ego that yields goes only ``ego_start_delay`` after a Clear, and
    0.7 s later it meets the car; an ego already under way (no yield before) goes now."""
    inputs = scenes.highway_merge(main_x=-140.0).inputs()
    yielded = {}
    for last_kind in (None, "yield"):
        for delay in (0.0, 0.7):
            params = with_params(
                follow_time_threshold=0.2, time_threshold=0.2, lead_time_threshold=0.2,
                emergency_ttc=0.1, follower_deceleration=10.0, ego_max_speed=12.0,
                ego_start_delay=delay,
            )
            _, fresh = impl.decide(inputs, DeciderState(), params, scenes.STAMP)
            state = DeciderState(stop_line=fresh.stop_line, last_kind=last_kind)
            d, _ = impl.decide(inputs, state, params, scenes.STAMP)
            yielded[last_kind, delay] = 40 in getattr(d.decision, "yield_to", [])
    assert yielded == {(None, 0.0): False, (None, 0.7): False, ("yield", 0.0): False, ("yield", 0.7): True}


def test_the_start_delay_runs_down_from_the_first_clear():
    params = with_params(ego_start_delay=0.6, clear_hold_time=0.5, hold_enabled=True)
    assert start_delay(DeciderState(last_kind="yield", last_collision=10.0), 10.3, params) == 0.6
    # the decider's hold ended at 10.5: its first Clear; 0.2 s later 0.4 s of the FSM's are left
    clear = DeciderState(last_kind="clear", last_collision=10.0)
    assert start_delay(clear, 10.7, params) == pytest.approx(0.4)
    assert start_delay(clear, 11.5, params) == 0.0
    assert start_delay(DeciderState(last_kind="clear"), 10.7, params) == 0.0  # never yielded
    assert start_delay(DeciderState(last_kind="committed", last_collision=10.0), 10.7, params) == 0.0


def test_perception_latency_starts_a_yielding_ego_later_still():
    """Objects decided on 0.1 s after they were seen: ego acts on the decision that much later
    than the instant it is on, on top of the FSM's hold; an ego under way is not delayed."""
    params = with_params(ego_start_delay=0.6, perception_latency=0.1, clear_hold_time=0.5, hold_enabled=True)
    assert start_delay(DeciderState(last_kind="yield", last_collision=10.0), 10.3, params) == pytest.approx(0.7)
    clear = DeciderState(last_kind="clear", last_collision=10.0)
    assert start_delay(clear, 10.7, params) == pytest.approx(0.5)
    assert start_delay(clear, 11.3, params) == 0.0
    assert start_delay(DeciderState(last_kind="clear"), 10.7, params) == 0.0


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_yielding_ego_with_perception_latency_yields_where_its_hold_alone_would_not(impl):
    """The main-road car of the test above: with a start delay of 0.15 s ego still makes it;
    with the objects 0.2 s old when decided on, ego goes 0.35 s after the instant they show,
    and meets the car."""
    inputs = scenes.highway_merge(main_x=-140.0).inputs()
    yielded = {}
    for latency in (0.0, 0.2):
        params = with_params(
            follow_time_threshold=0.2, time_threshold=0.2, lead_time_threshold=0.2,
            emergency_ttc=0.1, follower_deceleration=10.0, ego_max_speed=12.0,
            ego_start_delay=0.15, perception_latency=latency,
        )
        _, fresh = impl.decide(inputs, DeciderState(), params, scenes.STAMP)
        state = DeciderState(stop_line=fresh.stop_line, last_kind="yield")
        d, _ = impl.decide(inputs, state, params, scenes.STAMP)
        yielded[latency] = 40 in getattr(d.decision, "yield_to", [])
    assert yielded == {0.0: False, 0.2: True}


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_crossing_car_is_judged_by_the_crossing_window(impl):
    """Figure 4's A3 crosses ego's path (TTC 0.25 s): follow_time_threshold has no say."""
    kinds = _kinds(impl, scenes.figure4().inputs(), 3)
    assert kinds == {(0.2, 0.2): False, (6.0, 0.2): False, (0.2, 6.0): True, (6.0, 6.0): True}


def _merge_with_a_slow_turn():
    """The highway merge's route frame, ego on it, and its lanes with the turn lane m2 at 8 m/s."""
    inputs = scenes.highway_merge().inputs()
    memo = DeciderMemo()
    frame = memo.route_frame(inputs.route, P)
    s_ego, _ = ego_on_route(frame, inputs.ego)
    lanes = memo.map_index(inputs.lanes).lanes
    return memo, frame, s_ego, {**lanes, "m2": lanes["m2"].model_copy(update={"speed_limit": 8.0})}


def test_ego_is_modelled_braking_comfortably_to_a_lower_limit_ahead():
    # A turn's lane at 8 m/s after the ramp: ego at 12 m/s must be at 8 m/s where it starts
    # and slows at comfort_deceleration before it, not at the lane's first waypoint.
    memo, frame, s_ego, lanes = _merge_with_a_slow_turn()
    params = with_params(ego_max_speed=22.2)
    t, v = arrival_times(frame, s_ego=s_ego, speed=12.0, s_end=s_ego + 60.0, lanes=lanes, params=params)
    s_turn = frame.s[np.argmax(np.array(frame.lane_ids) == "m2")]
    on = (frame.s >= s_turn) & (frame.s <= s_ego + 60.0)
    np.testing.assert_allclose(v[on], 8.0, atol=1e-9)
    before = (frame.s > s_ego) & (frame.s < s_turn)
    envelope = np.sqrt(8.0**2 + 2.0 * P.comfort_deceleration * (s_turn - frame.s[before]))
    accelerating = np.sqrt(12.0**2 + 2.0 * P.ego_acceleration * (frame.s[before] - s_ego))
    np.testing.assert_allclose(v[before], np.minimum(envelope, accelerating), rtol=2e-2)
    # and it arrives later than at its approach speed
    assert t[on][-1] > (frame.s[on][-1] - s_ego) / 12.0


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_fast_agent_likely_to_stop_is_still_checked_on_its_other_modes(impl):
    """The oncoming car at 12 m/s has 0.99 on stopping short of the junction and 0.01 on
    driving straight across ego's turn: believed, the stop mode hides the crossing (0.01 is
    below min_mode_probability); while it is faster than stop_mode_speed it is not."""
    sc = scenes.left_turn()
    lanes = sc.path("in_2", "j_2_s", "out_0")
    car = sc.agents[0]
    crossing = car.modes[0].model_copy(update={"probability": 0.01})
    halting = scenes.mode("stop", 0.99, lanes[:1], scenes.along(lanes, (-1.75, 35.0), 12.0, decel=4.0))
    sc.agents = [car.model_copy(update={"modes": [crossing, halting]})]
    inputs = sc.inputs()
    yielded = {}
    for speed in (3.0, 30.0):
        d, _ = impl.decide(inputs, DeciderState(), with_params(stop_mode_speed=speed), scenes.STAMP)
        yielded[speed] = 30 in getattr(d.decision, "yield_to", [])
    assert yielded == {3.0: True, 30.0: False}


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_car_at_its_own_line_queued_behind_one_in_the_junction_is_not_taken_to_wait(impl):
    """The oncoming car stands at its lane's give-way line (there for the left turn) while it
    means to go straight across ego's turn. Alone it counts as waiting at its line and keeps
    its standing prediction; behind a left-turner standing in the junction it goes as soon as
    that one goes, so it is re-predicted pulling away, and ego yields to it."""
    yielded = {}
    for with_turner in (False, True):
        sc = scenes.left_turn(oncoming_y=8.25, oncoming_speed=0.0)
        sc.stop_lines.append(scenes.stop_line("sl_oncoming", sc.lanes["in_2"]))
        if with_turner:
            sc.agents.append(scenes.agent_on(31, sc.path("j_2_l", "out_1"), (-1.75, 3.5), 0.0, kind="left"))
        d, _ = impl.decide(sc.inputs(), DeciderState(), P, scenes.STAMP)
        yielded[with_turner] = 30 in getattr(d.decision, "yield_to", [])
    assert yielded == {False: False, True: True}


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_car_at_its_own_line_is_taken_to_wait_only_if_ego_does_not_give_way_to_it(impl):
    """The oncoming car stands at a give-way line of its own lane. Where the map does not say
    who goes first, or says ego's line gives way to others only, it keeps its standing
    prediction; where ego's line gives way to that lane, it goes as soon as its own priority
    traffic allows, ego or no ego: re-predicted pulling away, and ego yields to it."""
    yielded = {}
    for over_ego in (None, ("in_1",), ("in_1", "in_2")):
        sc = scenes.left_turn(oncoming_y=8.25, oncoming_speed=0.0)
        sc.stop_lines = [scenes.stop_line("sl_left", sc.lanes["in_0"], right_of_way=over_ego)]
        sc.stop_lines.append(scenes.stop_line("sl_oncoming", sc.lanes["in_2"]))
        d, _ = impl.decide(sc.inputs(), DeciderState(), P, scenes.STAMP)
        yielded[over_ego] = 30 in getattr(d.decision, "yield_to", [])
    assert yielded == {None: False, ("in_1",): False, ("in_1", "in_2"): True}


@pytest.mark.parametrize("impl", [core, reference], ids=["core", "reference"])
def test_a_car_at_its_own_line_waits_for_the_link_ego_takes_not_for_its_lanes_other_links(impl):
    """Ego's lane gives way to the oncoming minor road on its left turn only (a SUMO
    crossroads: the left turn waits for the oncoming straight link, the straight link for the
    main road alone). Going straight, ego goes before an oncoming car that stands at its own
    line to turn left across ego's way: where the map lists the priority lanes per link, that
    car keeps its standing prediction; with one list for every link of ego's lane it is
    taken to go first, re-predicted pulling away, and ego yields to it. Turning left, ego
    yields to an oncoming car going straight either way."""
    union = ["in_1", "in_2", "in_3"]
    by_link = {"j_0_s": ["in_1", "in_3"], "j_0_l": union}
    yielded = {}
    for route, turn in ((("in_0", "j_0_s", "out_2"), "l"), (("in_0", "j_0_l", "out_3"), "s")):
        for per_link in (False, True):
            sc = scenes.left_turn()
            sc.ego_route = list(route)
            sc.agents = [scenes.at_line(sc, 30, 2, turn=turn)]
            sc.stop_lines = [
                scenes.stop_line("sl_0", sc.lanes["in_0"], right_of_way=union, by_link=by_link if per_link else None),
                scenes.stop_line("sl_2", sc.lanes["in_2"]),
            ]
            d, _ = impl.decide(sc.inputs(), DeciderState(), P, scenes.STAMP)
            yielded[route[1], per_link] = 30 in getattr(d.decision, "yield_to", [])
    assert yielded == {("j_0_s", False): True, ("j_0_s", True): False, ("j_0_l", False): True, ("j_0_l", True): True}


def test_the_kept_speed_envelope_gives_the_same_times_as_one_computed_each_cycle():
    memo, frame, s_ego, lanes = _merge_with_a_slow_turn()
    for ds, speed, s_end in [(0.0, 12.0, 60.0), (5.0, 9.0, 55.0), (11.0, 0.0, 49.0), (11.0, 3.0, 80.0)]:
        kw = dict(s_ego=s_ego + ds, speed=speed, s_end=s_ego + s_end, lanes=lanes, params=P)
        fresh = arrival_times(frame, **kw)
        kept = arrival_times(frame, memo=memo, **kw)
        assert np.array_equal(fresh[0], kept[0]) and np.array_equal(fresh[1], kept[1])
    # the memo keeps a value while the same objects and equal values come in
    made = []
    for inputs_, values in [((frame, lanes, P), (5,)), ((frame, lanes, P), (5,)), ((frame, dict(lanes), P), (5,)),
                            ((frame, lanes, P), (6,))]:
        memo.kept("probe", inputs_, lambda: made.append(1) or len(made), values=values)
    assert len(made) == 3
