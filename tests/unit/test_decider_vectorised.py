"""What the vectorised core's speed rests on: densifying, pair selection and the shared
setup give what the per-point reference computes, the route frame memo is safe, and the
decision stays a valid v1 message."""

import numpy as np
import pytest

from giveway.runtime.params import load_params
from giveway.schemas import decode, encode
from giveway.schemas.v1 import YieldDecision
from giveway.services.yield_decider import agent_paths, core, reference, reprediction, vectorised
from giveway.services.yield_decider.area import find_area
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.memo import DeciderMemo
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.services.yield_decider.route_frame import ego_on_route
from giveway.testing import decider_scenes as scenes

# these tests read every agent's filter from the decision
P = load_params(DeciderParams, DEFAULT_PARAMS, ["list_filtered_agents=true"])


def assert_same(a: YieldDecision, b: YieldDecision) -> None:
    da, db = a.decision, b.decision
    assert da.kind == db.kind
    assert getattr(da, "yield_to", None) == getattr(db, "yield_to", None)
    assert a.leader == b.leader
    assert len(da.agents) == len(db.agents)
    for x, y in zip(da.agents, db.agents, strict=True):
        assert (x.track_id, x.verdict, x.mode_index) == (y.track_id, y.verdict, y.mode_index)
        for name in ("ttc", "lateral_gap", "longitudinal_gap", "conflict_arc_length"):
            u, v = getattr(x, name), getattr(y, name)
            assert (u is None) == (v is None), (x.track_id, name)
            if u is not None:
                assert u == pytest.approx(v, abs=1e-6), (x.track_id, name)


def varied(n: int, seed: int) -> scenes.Scene:
    """The crowded scene with agents of random sizes, so the safety reach differs per mode."""
    sc = scenes.crowded(n, seed)
    rng = np.random.default_rng(seed + 1000)
    sc.agents = [
        a.model_copy(
            update={
                "object": a.object.model_copy(
                    update={
                        "length": float(rng.uniform(0.5, 12.0)),
                        "width": float(rng.uniform(0.5, 2.6)),
                    }
                )
            }
        )
        for a in sc.agents
    ]
    return sc


@pytest.mark.parametrize("n, seed", [(5, 11), (15, 12), (25, 13), (30, 14), (30, 15)])
def test_core_and_reference_agree_on_more_crowded_scenes(n: int, seed: int):
    inputs = scenes.crowded(n, seed).inputs()
    c, cs = core.decide(inputs, DeciderState(), P, scenes.STAMP)
    r, rs = reference.decide(inputs, DeciderState(), P, scenes.STAMP)
    assert_same(c, r)
    assert cs == rs


@pytest.mark.parametrize("n, seed", [(20, 21), (30, 22)])
def test_core_and_reference_agree_with_agents_of_every_size(n: int, seed: int):
    inputs = varied(n, seed).inputs()
    c, _ = core.decide(inputs, DeciderState(), P, scenes.STAMP)
    r, _ = reference.decide(inputs, DeciderState(), P, scenes.STAMP)
    assert_same(c, r)
    assert {a.verdict for a in c.decision.agents} >= {"collision", "no_intersection"}


def test_densify_inserts_the_points_the_reference_inserts():
    rng = np.random.default_rng(3)
    paths = []
    for _ in range(12):
        k = int(rng.integers(1, 9))
        t = np.cumsum(rng.uniform(0.1, 0.5, k))
        xy = np.cumsum(rng.normal(0.0, 3.0, (k, 2)), axis=0)
        yaw = rng.uniform(-3.0, 3.0, k)
        paths.append([(t[i], xy[i, 0], xy[i, 1], yaw[i], 1.0) for i in range(k)])
    rows = np.array([p[:4] for path in paths for p in path]).T
    run = np.repeat(np.arange(len(paths)), [len(p) for p in paths])
    got, src = vectorised._densify(rows, run, 2.0)
    dense = [reference._densify(path, 2.0, (0.0, 0.0)) for path in paths]
    want = np.array([q for path in dense for q in path])
    assert got.shape == (4, len(want))
    np.testing.assert_allclose(got.T, want[:, :4], rtol=0.0, atol=1e-12)
    # every inserted point starts from a raw point of its own path
    assert np.array_equal(run[src], np.repeat(np.arange(len(paths)), [len(d) for d in dense]))


def _crowded_paths():
    """The crowded scene's agents as the decider's paths, with the map index and objects."""
    inputs = scenes.crowded(40, 2).inputs()
    memo = DeciderMemo()
    frame = memo.route_frame(inputs.route, P)
    s_ego, _ = ego_on_route(frame, inputs.ego)
    index = memo.map_index(inputs.lanes)
    area = find_area(frame, s_ego=s_ego, stop_lines=inputs.stop_lines, lanes=index.lanes, params=P)
    assert area is not None
    objects = inputs.predictions.objects
    paths = agent_paths.agent_paths(
        area=area,
        ego=inputs.ego,
        objects=objects,
        skip=[False] * len(objects),
        index=index,
        stop_lines=inputs.stop_lines,
        params=P,
    )
    return paths, index, objects


def test_slow_agents_are_repredicted_as_arrays_that_the_reference_reads_as_points():
    paths, _, objects = _crowded_paths()
    assert all(isinstance(p.points, np.ndarray) and p.points.shape[1:] == (5,) for p in paths)
    # received v2 trajectories are read-only; re-predicted points are the decider's own arrays
    again = [p for p in paths if p.points.flags.writeable]
    kept = [p for p in paths if not p.points.flags.writeable]
    assert again and kept
    for p in again:
        assert abs(objects[p.agent].object.v) < P.slow_agent_threshold
        pts = agent_paths.point_list(p.points)
        assert all(isinstance(q, tuple) and len(q) == 5 for q in pts)
        assert pts[0][0] == 0.0 and pts[-1][0] == pytest.approx(P.reprediction_horizon)
    for p in kept:
        assert p.points is objects[p.agent].modes[p.mode].trajectory


def test_route_frame_is_reused_for_the_same_route_only():
    inputs = scenes.figure4().inputs()
    memo = DeciderMemo()
    a = memo.route_frame(inputs.route, P)
    assert memo.route_frame(inputs.route, P) is a
    other = inputs.route.model_copy()
    b = memo.route_frame(other, P)
    assert b is not a
    np.testing.assert_array_equal(a.xy, b.xy)
    coarse = DeciderParams.model_validate({**P.model_dump(), "route_spacing": 2.0})
    assert len(memo.route_frame(other, coarse).s) < len(b.s)
    with pytest.raises(ValueError):
        a.xy[0, 0] = 1.0  # shared across cycles: nobody may write into it


def test_the_route_frame_memo_changes_no_decision():
    inputs = scenes.crowded(30, 5).inputs()
    first, state = core.decide(inputs, DeciderState(), P, scenes.STAMP)
    again, _ = core.decide(inputs, DeciderState(memo=state.memo), P, scenes.STAMP)  # frame from the memo
    fresh = scenes.crowded(30, 5).inputs()  # a new route object: frame rebuilt
    rebuilt, _ = core.decide(fresh, DeciderState(memo=state.memo), P, scenes.STAMP)
    assert first == again == rebuilt


@pytest.mark.parametrize("n", [0, 10, 60])
def test_the_core_decision_is_a_valid_v1_message(n: int):
    inputs = scenes.crowded(n, 7).inputs()
    d, _ = core.decide(inputs, DeciderState(), P, scenes.STAMP)
    assert YieldDecision.model_validate(d.model_dump()) == d
    assert decode(encode(d, seq=1, source="test"), YieldDecision) == d


@pytest.mark.parametrize("speed", [0.0, 9.0])
def test_core_and_reference_agree_when_every_agent_or_none_is_repredicted(speed: float):
    sc = scenes.crowded(25, 31)
    sc.agents = [
        a.model_copy(update={"object": a.object.model_copy(update={"v": speed})})
        for a in sc.agents
    ]
    inputs = sc.inputs()
    c, _ = core.decide(inputs, DeciderState(), P, scenes.STAMP)
    r, _ = reference.decide(inputs, DeciderState(), P, scenes.STAMP)
    assert_same(c, r)
    assert any(a.verdict != "route_follower" for a in c.decision.agents)


def test_an_agent_near_the_route_that_never_meets_it_is_no_intersection_in_both():
    # Regression: a path with points in the window's box but none within intersect_distance
    # of a waypoint left filter 2 with no meeting point at all, and core raised IndexError.
    sc = scenes.figure4()
    lanes = sc.path("in_0", "j_0_s", "out_2")
    off = P.intersect_distance + 2.0
    traj = [(0.25 * k, 1.75 + off, -20.0 - 2.0 * k, -np.pi / 2, 8.0) for k in range(12)]
    far = scenes.agent(9, traj[0][1], traj[0][2], -np.pi / 2, 8.0, [scenes.mode("forward", 1.0, lanes, traj)], [])
    sc.agents = [far]
    inputs = sc.inputs()
    c, cs = core.decide(inputs, DeciderState(), P, scenes.STAMP)
    r, rs = reference.decide(inputs, DeciderState(), P, scenes.STAMP)
    assert_same(c, r)
    assert cs == rs
    assert c.decision.kind == "clear"
    assert [a.verdict for a in c.decision.agents] == ["no_intersection"]


@pytest.mark.parametrize("far", [1e7, 1e15, 1e300, -1.7e308])
def test_a_trajectory_that_jumps_far_is_cut_before_the_jump_in_both(far: float):
    # Regression: the densified path had one point per path_spacing of the jump (1e7 m:
    # 0.5 GB; 1e15: MemoryError; 1e300: negative repeats).
    sc = scenes.figure4()
    a3 = sc.agents[2]
    lanes = sc.path("in_3", "j_3_s", "out_1")
    traj = list(a3.modes[0].trajectory[:16]) + [(4.0, 0.0, far, 1.5708, 8.0)]
    sc.agents = [a3.model_copy(update={"modes": [scenes.mode("forward", 1.0, lanes, traj)]})]
    inputs = sc.inputs()
    c, cs = core.decide(inputs, DeciderState(), P, scenes.STAMP)
    r, rs = reference.decide(inputs, DeciderState(), P, scenes.STAMP)
    assert_same(c, r)
    assert cs == rs
    assert agent_paths.bounded([traj], inputs.ego, P) == [16]
    assert c.decision.agents[0].verdict in ("collision", "no_conflict")


def test_an_agent_far_away_is_not_checked_and_ego_far_off_its_route_fails_safe():
    sc = scenes.figure4()
    a3 = sc.agents[2]
    o = a3.object.model_copy(update={"x": 1e300, "y": -1e300})
    sc.agents = [a3.model_copy(update={"object": o})]
    d, _ = core.decide(sc.inputs(), DeciderState(), P, scenes.STAMP)
    assert [(a.verdict, a.lateral_offset) for a in d.decision.agents] == [("no_intersection", None)]
    for x in (1e300, sc.ego.pose.x + P.max_route_offset + 1.0):
        sc = scenes.figure4()
        sc.ego = sc.ego.model_copy(update={"pose": sc.ego.pose.model_copy(update={"x": x})})
        for impl in (core, reference):
            d, s = impl.decide(sc.inputs(), DeciderState(), P, scenes.STAMP)
            assert d.decision.kind == "fail_safe" and "from its route" in d.decision.reason
            assert s.last_kind == "fail_safe"


def _blocked_scene(x: float) -> scenes.Scene:
    """Ego's nose across the priority lane in_3 (y = -1.75); a car standing on in_3 at x."""
    sc = scenes.figure4()
    sc.ego = scenes.ego_at([sc.lanes["j_0_s"]], (1.75, -3.0), 0.0)
    sc.agents = [scenes.agent_on(3, sc.path("in_3", "j_3_s", "out_1"), (x, -1.75), 0.0)]
    return sc


def test_a_car_standing_because_ego_blocks_its_lane_is_not_repredicted_through_ego():
    # 2.25 m half length: the car's front is 1.4 m from ego's side, inside blocked_distance
    sc = _blocked_scene(1.75 - 0.9 - 1.4 - 2.25)
    for impl in (core, reference):
        d, _ = impl.decide(sc.inputs(), DeciderState(), P, scenes.STAMP)
        assert agent_verdict(d, 3) != "collision", impl.__name__
    off = DeciderParams.model_validate({**P.model_dump(), "blocked_distance": 0.0})
    for impl in (core, reference):
        d, _ = impl.decide(sc.inputs(), DeciderState(), off, scenes.STAMP)
        assert agent_verdict(d, 3) == "collision", impl.__name__  # re-predicted at lane speed
    # further away than blocked_distance it is a slow car like any other: re-predicted
    sc = _blocked_scene(1.75 - 0.9 - P.blocked_distance - 2.25 - 1.0)
    d, _ = core.decide(sc.inputs(), DeciderState(), P, scenes.STAMP)
    assert agent_verdict(d, 3) == "collision"


def test_an_unlikely_colliding_mode_is_reported_but_not_yielded_to():
    sc = scenes.figure4()
    a3 = sc.agents[2]
    lanes = sc.path("in_3", "j_3_s", "out_1")
    right = sc.path("in_3", "j_3_r", "out_0")
    likely = scenes.mode("right", 1.0 - P.min_mode_probability / 2, right, a3.modes[1].trajectory)
    unlikely = scenes.mode("forward", P.min_mode_probability / 2, lanes, a3.modes[0].trajectory)
    sc.agents = [a3.model_copy(update={"modes": [likely, unlikely]})]
    for impl in (core, reference):
        d, _ = impl.decide(sc.inputs(), DeciderState(), P, scenes.STAMP)
        assert d.decision.kind == "clear", impl.__name__
        v = d.decision.agents[0]
        assert v.verdict == "no_conflict" and v.mode_index == 1 and v.ttc < P.time_threshold
    every = DeciderParams.model_validate({**P.model_dump(), "min_mode_probability": 0.0})
    d, _ = core.decide(sc.inputs(), DeciderState(), every, scenes.STAMP)
    assert d.decision.kind == "yield" and d.decision.agents[0].mode_index == 1


def agent_verdict(d, track_id: int) -> str:
    return next(a.verdict for a in d.decision.agents if a.track_id == track_id)


@pytest.mark.parametrize("v0", [0.0, 2.0, 4.35, 6.0, 9.0])
def test_a_repredicted_slow_agent_pulls_away_from_the_floor_speed_up_to_the_limit(v0):
    # v(t) = max(floor, min(v0 + a t, max(limit, v0))), integrated finely, against the closed form
    t = np.linspace(0.0, 8.0, 16001)
    v = np.maximum(5.0, np.minimum(v0 + 1.5 * t, max(8.33, v0)))
    s = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))))
    dist, speed = reprediction.pull_away(np.array([[v0]]), floor=5.0, accel=1.5, limit=8.33, t=t[None, :])
    np.testing.assert_allclose(speed[0], v, atol=1e-12)
    np.testing.assert_allclose(dist[0], s, atol=1e-6)


def test_without_acceleration_a_slow_agent_keeps_the_authors_constant_speed():
    t = np.arange(0.0, 8.5, 0.5)
    dist, speed = reprediction.pull_away(np.array([[2.0], [6.0]]), floor=5.0, accel=0.0, limit=8.33, t=t)
    np.testing.assert_allclose(speed, [[5.0] * len(t), [6.0] * len(t)])
    np.testing.assert_allclose(dist, [5.0 * t, 6.0 * t])


def test_slow_agents_are_repredicted_pulling_away_to_their_lanes_limit():
    paths, index, objects = _crowded_paths()
    again = [p for p in paths if p.points.flags.writeable]
    assert again
    for p in again:
        limit = next(index.lanes[ln].speed_limit for ln in objects[p.agent].modes[p.mode].lane_ids if ln in index.lanes)
        v, v_obs = p.points[:, 4], abs(objects[p.agent].object.v)
        assert v[0] == pytest.approx(max(v_obs, min(P.slow_agent_speed, limit)))
        assert np.all(np.diff(v) >= -1e-12)
        ramp = v_obs + P.slow_agent_acceleration * P.reprediction_horizon
        assert v[-1] == pytest.approx(min(max(limit, v[0]), max(ramp, v[0])))


def test_bounding_many_trajectories_at_once_cuts_each_as_alone():
    rng = np.random.default_rng(3)
    ego = scenes.figure4().inputs().ego
    trajectories = []
    for k in range(40):
        n = int(rng.integers(1, 30))
        t = np.arange(n) * 0.5
        x = ego.pose.x + np.cumsum(rng.uniform(0.0, 8.0, n))
        pts = np.column_stack([t, x, np.full(n, ego.pose.y), np.zeros(n), np.full(n, 8.0)])
        if k % 3 == 0:
            pts[int(rng.integers(0, n)), 2] = 1e9  # a jump: cut before it
        if k % 5 == 0:
            pts[int(rng.integers(0, n)):, 1] += 500.0  # out of agent_range from there
        trajectories.append(pts)
    together = agent_paths.bounded(trajectories, ego, P)
    assert together == [agent_paths.bounded([t], ego, P)[0] for t in trajectories]
    assert any(k < len(t) for k, t in zip(together, trajectories, strict=True)) and any(
        k == len(t) for k, t in zip(together, trajectories, strict=True)
    )


def test_the_give_way_lines_along_a_route_are_kept_while_route_map_and_lines_are_the_same():
    inputs = scenes.crowded(10, 1).inputs()
    memo = DeciderMemo()
    frame = memo.route_frame(inputs.route, P)
    lanes = memo.map_index(inputs.lanes).lanes
    kept = memo.line_areas(frame, stop_lines=inputs.stop_lines, lanes=lanes, params=P)
    assert kept and memo.line_areas(frame, stop_lines=inputs.stop_lines, lanes=lanes, params=P) is kept
    other = inputs.stop_lines.model_copy()
    assert memo.line_areas(frame, stop_lines=other, lanes=lanes, params=P) is not kept
    s_ego, _ = ego_on_route(frame, inputs.ego)
    for s in (s_ego - 50.0, s_ego, s_ego + 40.0, s_ego + 400.0):
        fresh = find_area(frame, s_ego=s, stop_lines=inputs.stop_lines, lanes=lanes, params=P, front=2.25)
        reused = find_area(frame, s_ego=s, stop_lines=inputs.stop_lines, lanes=lanes, params=P, front=2.25,
                           candidates=kept)
        assert fresh == reused


def test_the_route_frame_names_each_stretch_by_the_lane_it_belongs_to():
    """Lanes joined end to start repeat the joint; the frame keeps it once, so a straight lane
    of two waypoints is the one segment after the joint: it is that lane's, not the one before."""
    from giveway.schemas.v1 import EgoRoute
    from giveway.services.yield_decider.route_frame import route_frame

    pts = [(0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (10.0, 0.0, 0.0), (20.0, 0.0, 0.0), (20.0, 0.0, 0.0), (60.0, 0.0, 0.0)]
    ids = ["a", "a", "junction", "junction", "exit", "exit"]
    route = EgoRoute(stamp=0.0, waypoints=pts, lane_ids=ids, arc_length=[0.0, 10.0, 10.0, 20.0, 20.0, 60.0])
    frame = route_frame(route, (0.0, 0.0), P)
    first = {lane: min(s for s, n in zip(frame.s, frame.lane_ids, strict=True) if n == lane) for lane in set(ids)}
    last = {lane: max(s for s, n in zip(frame.s, frame.lane_ids, strict=True) if n == lane) for lane in set(ids)}
    assert set(frame.lane_ids) == {"a", "junction", "exit"}
    assert last["a"] < 10.0 and first["junction"] == pytest.approx(10.0)
    assert last["junction"] < 20.0 and first["exit"] == pytest.approx(20.0) and last["exit"] == pytest.approx(60.0)


def test_a_give_way_line_on_a_lane_shorter_than_the_route_spacing_is_found_with_its_link():
    """A lane of 0.4 m (a median gap) gets no waypoint of the 1 m frame; its line is still
    placed, at its end, and the link ego takes after it is the lane after it, not one beyond."""
    from giveway.schemas.v1 import EgoRoute, Pose, StopLine, StopLines
    from giveway.services.yield_decider.area import line_areas
    from giveway.services.yield_decider.route_frame import route_frame

    pts = [(0.0, 0.0, 0.0), (10.2, 0.0, 0.0), (10.2, 0.0, 0.0), (10.6, 0.0, 0.0), (10.6, 0.0, 0.0), (20.0, 0.0, 0.0)]
    ids = ["a", "a", "median", "median", "junction", "junction"]
    route = EgoRoute(stamp=0.0, waypoints=pts, lane_ids=ids, arc_length=[0.0, 10.2, 10.2, 10.6, 10.6, 20.0])
    frame = route_frame(route, (0.0, 0.0), P)
    assert "median" not in frame.lane_ids and [sp.lane for sp in frame.spans] == ["a", "median", "junction"]
    line = StopLine(id="sl", lane="median", pose=Pose(x=10.6, y=0.0, yaw=0.0), kind="yield", source="test",
                    yield_links=["junction"])
    lines = StopLines(map_id="m", content_hash="0123456789", stop_lines=[line])
    (found,) = line_areas(frame, stop_lines=lines, lanes={}, params=P)
    assert found.s_stop == pytest.approx(10.6) and found.lanes_before == {"a", "median"}
    elsewhere = line.model_copy(update={"yield_links": ["other"]})
    assert line_areas(frame, stop_lines=lines.model_copy(update={"stop_lines": [elsewhere]}), lanes={}, params=P) == []
