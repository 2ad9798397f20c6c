"""Prediction core on hand-built lanes: junction, turn, roundabout, off-map, stop lines, seeds."""

import math

import numpy as np
import pytest

from giveway.geometry import point_at
from giveway.schemas.v1 import TrackedObject
from giveway.schemas.v3 import PredictedObjects
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.predictor import Predictor, build_graph
from giveway.services.prediction.wire import to_message
from giveway.testing.prediction_scenes import roundabout, stop_lines_at, t_junction

DT = 0.1


def route(lanes, ids):
    by = {ln.id: np.asarray(ln.waypoints)[:, :2] for ln in lanes.lanes}
    return np.concatenate([by[i] if k == 0 else by[i][1:] for k, i in enumerate(ids)])


def drive(lanes, ids, speed, duration, *, start=0.0, seed=0, stop_lines=None, **overrides):
    """Feed one agent following ``ids`` at ``speed(t, s)``: [(t, s, AgentPrediction, message)]."""
    params = PredictionParams(seed=seed, **overrides)
    predictor = Predictor(params, build_graph(lanes, stop_lines, params))
    line = route(lanes, ids)
    s, out = start, []
    for k in range(int(round(duration / DT))):
        t = k * DT
        v = speed(t, s)
        x, y, yaw = point_at(line, s)[0]
        objects = [TrackedObject(track_id=7, x=x, y=y, yaw=yaw, v=v, width=1.8, length=4.5)]
        result = predictor.step(objects, t)
        msg = to_message(result, objects, stamp=t, source_seq=k)
        # What goes on the wire (the dumped form, packed trajectories) validates back to it.
        assert PredictedObjects.model_validate(msg.model_dump()) == msg
        out.append((t, s, result.agents[0], msg))
        s += v * DT
    return out, predictor


def prob(agent, *lane_ids):
    """Probability of the modes that use any of ``lane_ids``."""
    return sum(m.probability for m in agent.modes if set(lane_ids) & set(m.lane_ids))


def test_straight_through_t_junction_keeps_the_straight_mode():
    lanes = t_junction()
    cycles, _ = drive(lanes, ["A", "Js", "B"], lambda t, s: 12.0, 8.0, start=70.0)
    # From 10 m before the split (A ends at s = 140) through the junction, straight dominates:
    # a car that would turn would be braking for the radius-10 curve by now.
    near = [(s, a) for _, s, a, _ in cycles if 130.0 <= s <= 165.0]
    assert len(near) > 20
    for s, agent in near:
        assert prob(agent, "Js", "B") > 0.8, s
    # Before the split both futures stay possible.
    assert any(0.2 < prob(a, "Jr") < 0.8 for _, s, a, _ in cycles if s < 100.0)


def slow_then_turn(t, s):
    return 12.0 if s < 100.0 else max(5.0, 12.0 - 2.0 * (t - 2.5))


def test_car_that_slows_and_turns_gets_the_turn_mode_within_1_5_s():
    lanes = t_junction()
    cycles, _ = drive(lanes, ["A", "Jr", "C"], slow_then_turn, 10.0, start=70.0)
    turn_start = next(t for t, s, _, _ in cycles if s >= 140.0)  # A ends at s = 140
    later = [a for t, _, a, _ in cycles if turn_start + 1.5 <= t]
    assert later
    for agent in later:
        assert prob(agent, "Jr", "C") > 0.8
    turning = [
        a
        for t, _, a, _ in cycles
        if turn_start + 1.5 <= t and any("Jr" in m.lane_ids for m in a.modes)
    ]
    assert turning and all(prob(a, "Jr") > 0.8 for a in turning)


def test_a_turn_mode_brakes_for_the_curve_and_the_straight_mode_keeps_its_speed():
    """12 m/s, 25 m before the radius-10 right turn: its mode slows to about the curve speed
    (sqrt(2.5 m/s² x 10 m) = 5 m/s) before the turn, braking at comfort_decel, so it gets
    there later than at 12 m/s; the straight mode keeps 12 m/s."""
    lanes = t_junction()
    cycles, _ = drive(lanes, ["A", "Jr", "C"], lambda t, s: 12.0, 0.5, start=115.0)
    agent = cycles[-1][2]
    turn = next(m for m in agent.modes if m.kind == "right")
    straight = next(m for m in agent.modes if m.kind == "forward")
    assert straight.trajectory[:, 4].min() > 11.0
    v = turn.trajectory[:, 4]
    assert v[0] > 11.0 and 4.0 < v.min() < 6.5
    assert np.all(np.diff(v[: int(np.argmin(v)) + 1]) <= 1e-9)  # braking until the slowest point
    dv = -np.diff(v[: int(np.argmin(v)) + 1]) / np.diff(turn.trajectory[: int(np.argmin(v)) + 1, 0])
    # already faster than comfortable braking allows here, it drops to that speed at once
    assert dv[0] > PredictionParams().comfort_decel
    assert dv[1:].max() <= PredictionParams().comfort_decel + 1e-6
    assert np.hypot(*(turn.trajectory[8, 1:3] - turn.trajectory[0, 1:3])) < 12.0 * 2.0 - 1.0


def test_a_lane_joint_is_no_hairpin():
    """Curvature is read over 5 m either side: a 3 cm segment at 60 degrees where two lanes
    meet, on a straight road, sets no curve speed; a radius-20 ring still reads 1/20."""
    from giveway.services.prediction.lanes import _curvature

    s = np.array([0.0, 10.0, 10.03, 20.0, 30.0])
    heading = np.array([0.0, math.radians(60.0), 0.0, 0.0])
    assert _curvature(s, heading).max() < 1e-9
    ring = np.linspace(0.0, math.pi / 2.0, 41)
    s_ring = 20.0 * ring
    seg = 0.5 * (ring[:-1] + ring[1:]) + math.pi / 2.0
    k = _curvature(s_ring, seg)
    assert np.allclose(k[8:-8], 1.0 / 20.0, rtol=0.02)


def test_turn_mode_kind_is_right_at_the_split():
    lanes = t_junction()
    cycles, _ = drive(lanes, ["A", "Jr", "C"], slow_then_turn, 9.0, start=70.0)
    kinds = {m.kind for _, s, a, _ in cycles if s < 130.0 for m in a.modes if "Jr" in m.lane_ids}
    assert kinds == {"right"}
    straight = {m.kind for _, s, a, _ in cycles if s < 130.0 for m in a.modes if "Js" in m.lane_ids}
    assert straight == {"forward"}


@pytest.mark.parametrize("exits", [True, False])
def test_roundabout_exit_versus_ring_follows_the_motion(exits):
    lanes = roundabout()
    ids = ["R3", "R0", "X0", "O0"] if exits else ["R3", "R0", "R1", "R2"]
    cycles, _ = drive(lanes, ids, lambda t, s: 7.0, 10.0, start=25.0)
    split = sum(np.hypot(*np.diff(route(lanes, [i]), axis=0).T).sum() for i in ["R3", "R0"])
    quarter = 0.5 * np.pi * 20.0
    # 1.5 s past the split, and (staying) before the ring's next exit makes it ambiguous again.
    after = [a for t, s, a, _ in cycles if split + 1.5 * 7.0 < s < split + quarter - 3.0]
    assert after
    taken = ("X0", "O0") if exits else ("R1", "R2")
    for agent in after:
        assert prob(agent, *taken) > 0.8
    before = [a for t, s, a, _ in cycles if split - 15.0 < s < split - 3.0]
    assert before and all(
        any("X0" in m.lane_ids for m in a.modes) and any("R1" in m.lane_ids for m in a.modes)
        for a in before
    )


def test_agent_off_every_lane_gets_constant_velocity():
    lanes = t_junction()
    params = PredictionParams()
    predictor = Predictor(params, build_graph(lanes, None, params))
    obj = TrackedObject(track_id=1, x=50.0, y=60.0, yaw=0.3, v=5.0, width=1.8, length=4.5)
    agent = predictor.step([obj], 1.0).agents[0]
    assert [m.kind for m in agent.modes] == ["constant_velocity"]
    assert agent.modes[0].probability == 1.0
    traj = agent.modes[0].trajectory
    assert traj[-1, 0] == pytest.approx(params.horizon)
    assert np.hypot(traj[-1, 1] - 50.0, traj[-1, 2] - 60.0) == pytest.approx(
        5.0 * params.horizon, rel=1e-6
    )


def test_no_map_predicts_constant_turn_rate_from_the_track():
    predictor = Predictor(PredictionParams())
    a = TrackedObject(track_id=3, x=0.0, y=0.0, yaw=0.0, v=10.0, width=1.8, length=4.5)
    b = TrackedObject(track_id=3, x=1.0, y=0.0, yaw=0.05, v=10.0, width=1.8, length=4.5)
    predictor.step([a], 0.0)
    mode = predictor.step([b], 0.1).agents[0].modes[0]
    assert mode.kind == "constant_velocity"
    one_second = round(1.0 / predictor.params.time_step)
    assert mode.trajectory[one_second, 0] == pytest.approx(1.0)
    assert mode.trajectory[one_second, 3] == pytest.approx(0.05 + 0.5 * 1.0, abs=1e-9)  # 0.5 rad/s for 1 s


def test_probabilities_sum_to_one_and_limits_hold():
    lanes = t_junction()
    cycles, _ = drive(lanes, ["A", "Jr", "C"], slow_then_turn, 10.0, start=70.0)
    for _, _, agent, msg in cycles:
        assert abs(sum(m.probability for m in agent.modes) - 1.0) <= 1e-9
        assert isinstance(msg, PredictedObjects)
        for obj in msg.objects:
            assert len(obj.modes) <= 16
            assert all(len(m.trajectory) <= 200 and m.trajectory[0][0] == 0.0 for m in obj.modes)
            assert obj.object.track_id == 7


def test_stop_mode_halts_at_the_stop_line_and_stopped_agent_keeps_forward():
    lanes = t_junction()
    stops = stop_lines_at(lanes, ["A"])
    cycles, _ = drive(
        lanes,
        ["A", "Js", "B"],
        lambda t, s: max(0.0, 10.0 - 2.0 * t),
        7.0,
        start=115.0,
        stop_lines=stops,
    )
    agent = cycles[-1][2]
    kinds = [m.kind for m in agent.modes]
    assert "stop" in kinds and "forward" in kinds  # a car stopped at the line may still go
    stop = next(m for m in agent.modes if m.kind == "stop")
    assert stop.lane_ids == ("A",)
    end = stop.trajectory[-1]
    assert end[4] == 0.0 and end[1] <= -10.0 + 1e-6
    moving = [a for t, s, a, _ in cycles if t < 1.0]
    stop_traj = next(m for m in moving[-1].modes if m.kind == "stop").trajectory
    assert stop_traj[-1, 4] == 0.0 and stop_traj[-1, 1] == pytest.approx(-10.0, abs=0.2)


def test_same_seed_same_output_other_seed_same_winners():
    lanes = t_junction()
    a, pa = drive(lanes, ["A", "Jr", "C"], slow_then_turn, 10.0, start=70.0, seed=0)
    b, pb = drive(lanes, ["A", "Jr", "C"], slow_then_turn, 10.0, start=70.0, seed=0)
    c, pc = drive(lanes, ["A", "Jr", "C"], slow_then_turn, 10.0, start=70.0, seed=11)
    for (_, _, x, _), (_, _, y, _) in zip(a, b, strict=True):
        assert [m.probability for m in x.modes] == [m.probability for m in y.modes]
        assert all(
            np.array_equal(m.trajectory, n.trajectory)
            for m, n in zip(x.modes, y.modes, strict=True)
        )
    assert np.array_equal(pa.tracks[7].pv, pb.tracks[7].pv)
    assert not np.array_equal(pa.tracks[7].pv, pc.tracks[7].pv)

    def winners(cycles):
        return [
            max(ag.modes, key=lambda m: m.probability).lane_ids
            for t, s, ag, _ in cycles
            if s > 142.0
        ]

    assert winners(a) == winners(c) and winners(a)
    straight = [
        drive(lanes, ["A", "Js", "B"], lambda t, s: 12.0, 7.0, start=70.0, seed=seed)[0]
        for seed in (0, 11)
    ]
    assert [w for w in winners(straight[0])] == [w for w in winners(straight[1])]


def test_lost_track_is_forgotten_and_reappearing_track_continues():
    lanes = t_junction()
    params = PredictionParams(track_timeout=1.0)
    predictor = Predictor(params, build_graph(lanes, None, params))
    obj = TrackedObject(track_id=5, x=-60.0, y=0.0, yaw=0.0, v=10.0, width=1.8, length=4.5)
    other = TrackedObject(track_id=6, x=-100.0, y=0.0, yaw=0.0, v=10.0, width=1.8, length=4.5)
    predictor.step([obj], 0.0)
    pv = predictor.tracks[5].pv.copy()
    predictor.step([other], 0.5)
    assert 5 in predictor.tracks  # within the timeout the filter is kept
    predictor.step([obj.model_copy(update={"x": -50.0})], 0.6)
    assert not np.array_equal(predictor.tracks[5].pv, pv)
    predictor.step([other], 2.0)
    assert 5 not in predictor.tracks


def test_a_scene_after_an_empty_one_gets_what_it_gets_alone():
    """The closed loop runs many episodes through one service: an episode's particles must
    not depend on the traffic of the episodes before it."""
    lanes = t_junction()
    params = PredictionParams(track_timeout=1.0)
    car = TrackedObject(track_id=5, x=-60.0, y=0.0, yaw=0.0, v=10.0, width=1.8, length=4.5)
    earlier = TrackedObject(track_id=9, x=-100.0, y=0.0, yaw=0.0, v=8.0, width=1.8, length=4.5)

    def run(history):
        predictor = Predictor(params, build_graph(lanes, None, params))
        for t in history:
            predictor.step([earlier], t)
        predictor.step([], 50.0)
        predictor.step([car], 50.1)
        return predictor.tracks[5].pv.copy(), predictor.tracks[5].hyp.copy()

    alone = run([])
    for history in ([0.0], [0.0, 0.1, 0.2, 0.3]):
        after = run(history)
        assert np.array_equal(after[0], alone[0]) and np.array_equal(after[1], alone[1])


def test_a_reset_predicts_an_earlier_time_as_a_fresh_predictor_does():
    """A source run again from an earlier time (the node resets on it): its traffic gets what
    it would get from a fresh predictor; without the reset the tracks of before, stamped
    ahead of the new time, would never expire and the random stream would go on."""
    lanes = t_junction()
    params = PredictionParams()
    car = TrackedObject(track_id=5, x=-60.0, y=0.0, yaw=0.0, v=10.0, width=1.8, length=4.5)
    other = TrackedObject(track_id=9, x=-100.0, y=0.0, yaw=0.0, v=8.0, width=1.8, length=4.5)

    def run(predictor):
        return [predictor.step([car], 1.0 + 0.1 * k) for k in range(3)]

    fresh = run(Predictor(params, build_graph(lanes, None, params)))
    used = Predictor(params, build_graph(lanes, None, params))
    for k in range(20):
        used.step([car.model_copy(update={"x": -80.0 + k}), other], 100.0 + 0.1 * k)
    used.reset()
    assert len(used.tracks) == 0
    again = run(used)
    for a, b in zip(fresh, again, strict=True):
        for x, y in zip(a.agents[0].modes, b.agents[0].modes, strict=True):
            assert x.kind == y.kind and x.probability == y.probability
            assert np.array_equal(x.trajectory, y.trajectory)
    assert set(used.tracks) == {5}


def test_malformed_agents_are_rejected_with_a_reason():
    predictor = Predictor(PredictionParams())
    good = TrackedObject(track_id=1, x=0.0, y=0.0, yaw=0.0, v=1.0, width=1.8, length=4.5)
    nan = TrackedObject.model_construct(
        track_id=2,
        x=math.nan,
        y=0.0,
        z=0.0,
        yaw=0.0,
        v=1.0,
        width=1.8,
        length=4.5,
        height=1.5,
        object_class="car",
    )
    result = predictor.step([good, nan, good], 0.0)
    assert [a.track_id for a in result.agents] == [1]
    reasons = dict(result.rejected)
    assert "non-finite" in reasons[1] and "twice" in reasons[2]


def test_many_branches_are_capped_at_max_modes():
    from giveway.testing.prediction_scenes import grid_map

    lanes = grid_map(4, spacing=60.0)
    params = PredictionParams(horizon=20.0, max_modes=5)
    predictor = Predictor(params, build_graph(lanes, None, params))
    lane = next(ln for ln in lanes.lanes if not ln.is_junction)
    x, y, yaw = lane.waypoints[0]
    agent = predictor.step(
        [TrackedObject(track_id=1, x=x, y=y, yaw=yaw, v=13.0, width=1.8, length=4.5)], 0.0
    ).agents[0]
    assert 1 < len(agent.modes) <= 5
    assert all(len(m.trajectory) == params.points for m in agent.modes)


def test_empty_object_list_gives_empty_prediction():
    params = PredictionParams()
    for graph in (None, build_graph(t_junction(), None, params)):
        result = Predictor(params, graph).step([], 3.0)
        assert result.agents == [] and result.rejected == []
        assert to_message(result, [], stamp=3.0, source_seq=9).objects == []


def test_extreme_but_valid_values_give_finite_predictions():
    params = PredictionParams()
    for graph in (None, build_graph(t_junction(), None, params)):
        predictor = Predictor(params, graph)
        big = 1.7e308
        first = [
            TrackedObject(track_id=1, x=big, y=-big, yaw=big, v=100.0, width=1.8, length=4.5),
            TrackedObject(track_id=2, x=-60.0, y=0.0, yaw=0.0, v=-5.0, width=1.8, length=4.5),
        ]
        predictor.step(first, 1.0)
        second = [o.model_copy(update={"yaw": -o.yaw}) for o in first]
        result = predictor.step(second, 1.1)
        msg = to_message(result, second, stamp=1.1, source_seq=1)
        predicted = {o.object.track_id for o in msg.objects}
        assert predicted | {i + 1 for i, _ in result.rejected} == {1, 2}
        for agent in result.agents:
            assert all(np.isfinite(m.trajectory).all() for m in agent.modes)
