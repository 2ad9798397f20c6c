"""Pure parts of the closed loop: pose conversion, speed commands, baselines, referee, routes, scenarios."""

import math
from dataclasses import replace
from pathlib import Path

import pytest
import sumolib

from giveway.schemas.v1 import BehaviorState
from giveway.sim import referee, scenarios
from giveway.sim.baselines import baseline_speed
from giveway.sim.params import RefereeParams, load
from giveway.sim.pipeline_policy import speed_command
from giveway.sim.route import ego_route_message, lane_route
from giveway.sim.sumo_io import center_pose, turn_signal


def test_center_is_half_a_length_behind_the_front_bumper():
    # SUMO angle 0 = heading north = yaw pi/2; the centre lies south of the front bumper.
    x, y, yaw = center_pose((10.0, 20.0), 0.0, 4.0)
    assert yaw == pytest.approx(math.pi / 2)
    assert (x, y) == pytest.approx((10.0, 18.0))
    x, y, yaw = center_pose((0.0, 0.0), 90.0, 5.0)  # heading east
    assert yaw == pytest.approx(0.0, abs=1e-12)
    assert (x, y) == pytest.approx((-2.5, 0.0), abs=1e-12)


def _state(name, target, stop=None):
    return BehaviorState(
        stamp=1.0, state=name, target_speed=target, stop_distance=stop, since=0.0, reason="t"
    )


@pytest.mark.parametrize(
    ("bits", "signal"),
    [(0, "off"), (1, "right"), (2, "left"), (3, "hazard"), (4, "hazard"), (1 | 8, "right"), (2 | 16, "left")],
)
def test_sumo_signal_bits_become_the_perceived_turn_signal(bits, signal):
    # TraCI: bit 0 right indicator, bit 1 left, bit 2 hazard lights; brake lights (3) and
    # the rest say nothing of a turn.
    assert turn_signal(bits) == signal


def test_speed_command_caps_a_stop_at_the_front_bumper_stop_point_without_compensating():
    assert (
        speed_command(_state("Forward", 8.0, 1.0), 2.5) == 8.0
    )  # Follow/Forward gaps are no stops
    capped = speed_command(_state("YieldStop", 8.0, 10.0), 2.5)
    # stop_distance is already from the front bumper: no half length, no second margin
    assert capped == pytest.approx(math.sqrt(2 * 2.5 * 10.0))
    assert speed_command(_state("YieldStop", 8.0, 0.0), 2.5) == 0.0
    assert speed_command(_state("YieldWait", 3.0, 0.4), 2.5) == pytest.approx(math.sqrt(2.0))
    assert speed_command(_state("YieldWait", 3.0, -0.2), 2.5) == 0.0
    assert speed_command(_state("EmergencyStop", 5.0), 2.5) == 0.0


def test_always_stop_brakes_for_the_line_waits_then_goes():
    area = type("A", (), {"stop_s": 100.0, "incoming_lane": "in_0"})()
    route = type("R", (), {"areas": [area]})()
    waited: dict[str, float] = {}
    args = dict(speed_limit=13.9, route=route, front_gap=0.0, decel=2.5, wait_s=2.0, stopped_speed=0.1)
    approach = baseline_speed("always-stop", s=80.0, waited=waited, t=10.0, speed=10.0, **args)
    assert approach == pytest.approx(math.sqrt(2 * 2.5 * 20.0))
    assert (
        baseline_speed("always-stop", s=99.8, waited=waited, t=11.0, speed=0.0, **args)
        == 0.0
    )
    assert waited == {"in_0": 11.0}
    assert (
        baseline_speed("always-stop", s=99.8, waited=waited, t=12.0, speed=0.0, **args)
        == 0.0
    )
    assert (
        baseline_speed("always-stop", s=99.8, waited=waited, t=13.1, speed=0.0, **args)
        == 13.9
    )
    assert baseline_speed("never-yield", s=99.8, waited={}, t=0.0, speed=0.0, **args) == 13.9


def test_referee_reads_sumo_files_and_applies_its_thresholds(tmp_path: Path):
    ssm = tmp_path / "a.ssm.xml"
    ssm.write_text(
        '<SSMLog><conflict begin="1" end="2" ego="ego" foe="a">'
        '<minTTC time="1" value="1.2"/><maxDRAC time="1" value="2.0"/><PET time="NA" value="NA"/></conflict>'
        '<conflict begin="3" end="4" ego="ego" foe="b">'
        '<minTTC value="2.5"/><maxDRAC value="1.0"/><PET value="3.0"/></conflict>'
        '<conflict begin="5" end="6" ego="ego" foe="c">'
        '<minTTC value="NA"/><maxDRAC value="6.0"/><PET value="0.4"/></conflict>'
        # SSM's COLLISION type: TTC 0 while ego stands at its line, metres from the passing foe
        '<conflict begin="7" end="9" ego="ego" foe="d">'
        '<minTTC type="111" value="0.00" speed="0.00"/><maxDRAC type="2" value="0.00"/><PET value="NA"/></conflict>'
        '<conflict begin="7" end="9" ego="ego" foe="e">'
        '<minTTC type="111" value="0.00"/><maxDRAC type="2" value="5.00"/><PET value="NA"/></conflict></SSMLog>'
    )
    conflicts = referee.read_ssm(ssm)
    assert [c.foe for c in conflicts] == ["a", "b", "c", "d", "e"]
    assert conflicts[0].pet is None and conflicts[2].min_ttc is None and conflicts[3].min_ttc is None
    assert [c.foe for c in referee.serious(conflicts, RefereeParams())] == ["a", "c", "e"]
    col = tmp_path / "a.collision.xml"
    col.write_text(
        '<collisions><collision time="3" collider="x" victim="ego" type="junction"/>'
        '<collision time="4" collider="x" victim="y" type="junction"/></collisions>'
    )
    assert [c["collider"] for c in referee.read_collisions(col, "ego")] == ["x"]
    trip = tmp_path / "a.tripinfo.xml"
    trip.write_text(
        '<tripinfos><tripinfo id="ego" depart="10.0" arrival="-1" duration="55.0"/></tripinfos>'
    )
    assert referee.read_trip(trip, "ego") == {"depart": 10.0, "arrival": -1.0, "duration": 55.0}
    assert referee.read_collisions(tmp_path / "missing.xml", "ego") == []


def _other(vid, edge, lane, pos, length, speed, accel, leader=None, gap=None):
    return referee.Other(vid, edge, lane, pos, length, speed, accel, leader, gap)


def test_monitor_judges_disturbance_and_unnecessary_stops():
    area = referee.Area("J", 100.0, 110.0, frozenset({"main"}), frozenset({":J_1_0"}), "minor")
    m = referee.Monitor(RefereeParams(), [area], "ego")
    # ego stops at the line while a priority car is 1 s away: justified
    m.update(1.0, 95.0, 0.0, False, [_other("p", "main", "main_0", 90.0, 100.0, 10.0, 0.0)])
    assert m.justified_stops == [1.0] and m.unnecessary_stops == []
    m.update(1.1, 95.0, 5.0, False, [])
    # stops again with the priority car 50 s away: unnecessary
    m.update(2.0, 95.0, 0.0, False, [_other("p", "main", "main_0", 0.0, 100.0, 2.0, 0.0)])
    assert m.unnecessary_stops == [2.0]
    # ego inside the area: a priority car braking hard is disturbed, one behind ego on its own edge is not
    m.update(
        3.0,
        105.0,
        4.0,
        False,
        [
            _other("p", "main", "main_0", 80.0, 100.0, 8.0, -4.0),
            _other("q", "minor", "minor_0", 90.0, 100.0, 8.0, -5.0),
        ],
    )
    assert list(m.disturbed) == ["p"]
    assert "v=8.0 m/s on main_0" in m.disturbed["p"][2]


def test_a_car_turning_off_through_a_link_that_does_not_meet_ego_is_not_disturbed():
    area = referee.Area(
        "J", 100.0, 110.0, frozenset({"main"}), frozenset({":J_1_0"}), "minor",
        frozenset({("main", "east")}),
    )
    m = referee.Monitor(RefereeParams(), [area], "ego")
    exiting = _other("x", "main", "main_0", 80.0, 100.0, 8.0, -4.5)
    through = _other("p", "main", "main_0", 70.0, 100.0, 8.0, -4.0)
    m.update(3.0, 105.0, 4.0, False, [replace(exiting, next_edge="south"), replace(through, next_edge="east")])
    assert list(m.disturbed) == ["p"]


def test_priority_traffic_behind_ego_is_disturbed_only_within_the_headway():
    area = referee.Area("J", 100.0, 110.0, frozenset({"main"}), frozenset({":J_1_0"}), "minor")
    m = referee.Monitor(RefereeParams(), [area], "ego")
    # before ego merges: "near" and "far" come along the priority road, "later" is elsewhere
    m.update(
        1.0,
        90.0,
        6.0,
        False,
        [
            _other("near", "main", "main_0", 20.0, 100.0, 8.0, 0.0),
            _other("far", "main", "main_0", 5.0, 100.0, 8.0, 0.0),
            _other("later", "other", "other_0", 50.0, 100.0, 8.0, 0.0),
        ],
    )
    assert m.disturbed == {} and m.priority == {"near", "far"}
    # all follow ego on an edge the referee does not watch; 10 m at 8 m/s is 1.25 s, 49 m is 6 s;
    # "later" joined ego's road behind it from a link that never had priority over ego
    m.update(
        3.0,
        112.0,
        6.0,
        False,
        [
            _other("near", "out", "out_0", 5.0, 100.0, 8.0, -4.0, "ego", 10.0),
            _other("far", "ring", "ring_0", 5.0, 100.0, 8.0, -4.5, "ego", 49.0),
            _other("later", "out", "out_0", 2.0, 100.0, 8.0, -4.5, "ego", 6.0),
        ],
    )
    assert list(m.disturbed) == ["near"]
    assert "leader ego at 10.0 m" in m.disturbed["near"][2]


def test_a_priority_car_with_ego_ahead_is_judged_as_ego_follower_even_near_the_junction():
    area = referee.Area("J", 100.0, 110.0, frozenset({"ring"}), frozenset({":J_1_0"}), "minor")
    m = referee.Monitor(RefereeParams(), [area], "ego")
    cars = ("slow", "fast", "close")
    m.update(1.0, 90.0, 6.0, False, [_other(v, "ring", "ring_0", 20.0, 100.0, 6.0, 0.0) for v in cars])
    assert m.priority == set(cars)
    # ego (7 m/s) merged ahead of all three, which brake hard 40 m from the junction on the watched
    # ring edge: 30 m at 5 m/s is 6 s and not closing (it brakes joining the ring); 30 m at
    # 14 m/s is 2.1 s but 7 m/s faster than ego (2 s + 8.2 m to shed it at 3 m/s² is 36 m);
    # 8 m at 6 m/s is 1.3 s
    behind = {"slow": (5.0, 30.0), "fast": (14.0, 30.0), "close": (6.0, 8.0)}  # speed, gap
    braking = [_other(v, "ring", "ring_0", 60.0, 100.0, sp, -4.5, "ego", gap) for v, (sp, gap) in behind.items()]
    m.update(3.0, 112.0, 7.0, False, braking)
    assert sorted(m.disturbed) == ["close", "fast"]
    # the same braking with no leader or another leader is judged by the approach
    m2 = referee.Monitor(RefereeParams(), [area], "ego")
    m2.update(3.0, 112.0, 7.0, False, [_other("slow", "ring", "ring_0", 60.0, 100.0, 5.0, -4.5)])
    assert list(m2.disturbed) == ["slow"]


def test_a_car_braking_behind_its_own_slowing_leader_is_not_disturbed():
    area = referee.Area("J", 100.0, 110.0, frozenset({"main"}), frozenset({":J_1_0"}), "minor")
    m = referee.Monitor(RefereeParams(), [area], "ego")
    turner = _other("turner", "main", "main_0", 90.0, 100.0, 6.0, -2.5)
    # 14 m at 13 m/s is 1.1 s behind the slowing turner; 40 m is 3 s, too far to be following it
    close = _other("close", "main", "main_0", 71.0, 100.0, 13.0, -3.5, "turner", 14.0)
    far = _other("far", "main", "main_0", 45.0, 100.0, 13.0, -3.5, "turner", 40.0)
    # behind a leader that is not slowing, hard braking is not car following
    cruising = replace(turner, id="cruiser", accel=0.0)
    behind = _other("behind", "main", "main_0", 50.0, 100.0, 13.0, -3.5, "cruiser", 14.0)
    m.update(3.0, 105.0, 4.0, False, [turner, close, far, cruising, behind])
    assert sorted(m.disturbed) == ["behind", "far"]


@pytest.fixture(scope="module")
def roundabout(tmp_path_factory):
    return scenarios.build("roundabout", tmp_path_factory.mktemp("work"), 7)


def test_route_runs_incoming_internal_outgoing_with_a_yield_area(roundabout):
    net = sumolib.net.readNet(str(roundabout.net), withInternal=True)
    route = lane_route(net, ["in_S", "ring_SE", "ring_EN", "out_N"], "in_S_0")
    assert route.lanes[0] == "in_S_0" and route.lanes[-1] == "out_N_0"
    assert route.lanes[1].startswith(":rS_") and "ring_SE_0" in route.lanes
    (area,) = route.areas  # only the roundabout entry gives way
    assert area.incoming_lane == "in_S_0" and area.foe_edges == ("ring_WS",)
    # SUMO's request table: the ring's through link meets ego's entry, the exit beside it does not
    assert area.foe_links == (("ring_WS", "ring_SE"),)
    assert area.stop_s == pytest.approx(net.getLane("in_S_0").getLength())
    msg = ego_route_message(net, route, 3.0)
    assert msg.lane_ids[0] == "in_S_0" and set(msg.lane_ids) == set(route.lanes)
    assert all(b >= a for a, b in zip(msg.arc_length, msg.arc_length[1:], strict=False))
    assert msg.waypoints[0][:2] == pytest.approx(net.getLane("in_S_0").getShape()[0])


def test_every_suite_scenario_builds_with_ego_on_a_yielding_approach(tmp_path: Path):
    for name in scenarios.SUITES["standard"]:
        sc = scenarios.build(name, tmp_path, 3)
        again = scenarios.build(name, tmp_path, 3)
        assert sc.routes.read_text() == again.routes.read_text()
        assert scenarios.WARMUP <= sc.ego_depart <= scenarios.WARMUP + scenarios.MAX_EGO_SHIFT
        assert scenarios.build(name, tmp_path, 4).routes.read_text() != sc.routes.read_text()
        net = sumolib.net.readNet(str(sc.net), withInternal=True)
        traffic = __import__("yaml").safe_load((scenarios.DATA / name / "traffic.yaml").read_text())
        edges = traffic["ego"]["edges"]
        route = lane_route(net, edges, f"{edges[0]}_{traffic['ego']['depart_lane']}")
        assert route.areas, f"{name}: ego never gives way"
        assert route.areas[0].foe_edges, f"{name}: no priority approach at ego's yield junction"


def test_the_on_ramp_ends_beside_the_right_lane_not_across_the_road(tmp_path: Path):
    # Ego waits at the ramp's end: there it may touch the right lane's traffic, never the
    # left lane's. The ramp once ended 0.9 m from the left lane's centre, so the decider had
    # ego wait for a gap in both lanes at once (on_ramp deadlocks at 600-900 veh/h).
    net = sumolib.net.readNet(str(scenarios.build("on_ramp", tmp_path, 1).net), withInternal=True)
    x, y = net.getLane("RM_0").getShape()[-1]
    right, left = (net.getLane(f"AM_{i}") for i in (0, 1))
    width = right.getWidth()
    assert abs(y - right.getShape()[-1][1]) == pytest.approx(width, abs=0.3)
    assert abs(y - left.getShape()[-1][1]) > 1.8 * width


def test_unknown_scenario_and_missing_ego_are_clear_errors(tmp_path: Path, roundabout):
    with pytest.raises(KeyError, match="unknown scenario"):
        scenarios.build("moon_base", tmp_path, 1)
    routes = tmp_path / "r.rou.xml"
    routes.write_text(
        '<routes><vehicle id="car" depart="0"><route edges="in_S"/></vehicle></routes>'
    )
    with pytest.raises(ValueError, match="no <vehicle> or <trip> with id 'ego'"):
        scenarios.from_files(roundabout.net, routes, "ego", tmp_path, 1)


def test_sim_yaml_loads_and_rejects_unknown_keys(tmp_path: Path):
    p = load()
    assert p.bridge.step_length == 0.1 and "none" in p.noise
    bad = tmp_path / "bad.yaml"
    bad.write_text("bridge: {step_lenght: 0.2}\n")
    with pytest.raises(ValueError, match="step_lenght"):
        load(bad)


def test_pipeline_set_appends_to_the_closed_loop_settings_and_rejects_what_it_cannot_place():
    from giveway.sim import closed_loop
    from giveway.sim.eval import pipeline_settings

    SERVICE_SETTINGS = closed_loop.load().flags()
    got = pipeline_settings(["decider:follow_time_threshold=2.0", "prediction:particles=30"])
    assert got["decider"] == (*SERVICE_SETTINGS["decider"], "--set", "follow_time_threshold=2.0")
    assert got["prediction"] == ("--set", "particles=30")
    assert got["fsm"] == SERVICE_SETTINGS["fsm"]
    for bad in ("decider", "decider:follow_time_threshold", "router:x=1", "follow_time_threshold=2"):
        with pytest.raises(ValueError, match="SERVICE:KEY=VALUE"):
            pipeline_settings([bad])


def test_the_decider_is_told_the_noise_profiles_latency_and_an_override_still_wins():
    from giveway.runtime.params import load_params
    from giveway.services.yield_decider.params import DEFAULT_PARAMS as DECIDER_YAML
    from giveway.services.yield_decider.params import DeciderParams
    from giveway.sim.eval import pipeline_settings

    def latency(flags: tuple[str, ...]) -> float:
        sets = [v for k, v in zip(flags[::2], flags[1::2], strict=True) if k == "--set"]
        return load_params(DeciderParams, DECIDER_YAML, sets).perception_latency

    mild = load().noise["mild"].latency
    assert mild > 0.0
    assert latency(pipeline_settings([])["decider"]) == 0.0
    assert latency(pipeline_settings([], perception_latency=mild)["decider"]) == mild
    told = pipeline_settings(["decider:perception_latency=0.25"], perception_latency=mild)
    assert latency(told["decider"]) == 0.25


def test_the_closed_loops_settings_load_and_keep_wall_clock_watchdogs_out_of_lockstep():
    from giveway.runtime.params import load_params
    from giveway.services.fsm.params import DEFAULT_PARAMS as FSM_YAML
    from giveway.services.fsm.params import FsmParams
    from giveway.services.yield_decider.params import DEFAULT_PARAMS as DECIDER_YAML
    from giveway.services.yield_decider.params import DeciderParams
    from giveway.sim import closed_loop

    SERVICE_SETTINGS = closed_loop.load().flags()

    def overrides(service: str) -> list[str]:
        flags = SERVICE_SETTINGS[service]
        return [v for k, v in zip(flags[::2], flags[1::2], strict=True) if k == "--set"]

    fsm = load_params(FsmParams, FSM_YAML, overrides("fsm"))
    decider = load_params(DeciderParams, DECIDER_YAML, overrides("decider"))
    step_wait = load().bridge.lockstep_timeout
    # a step slower than these (but answered within lockstep_timeout) would otherwise step the
    # FSM on a stale input and make the lockstep run depend on the machine's speed
    assert min(fsm.decision_timeout, fsm.ego_timeout, decider.prediction_timeout) > step_wait
    assert fsm.cruise_speed == decider.ego_max_speed and fsm.max_accel == decider.ego_acceleration


def test_the_closed_loops_settings_refuse_an_unknown_service_or_key(tmp_path: Path):
    from giveway.runtime.params import ParamsError
    from giveway.sim import closed_loop

    for text, problem in (
        ("lockstep_watchdog: 10.0\nservices: {router: {x: 1}}\n", "router"),
        ("lockstep_watchdg: 10.0\nservices: {}\n", "lockstep_watchdg"),
        ("lockstep_watchdog: 10.0\nservices: {fsm: {cruise_speed: [1]}}\n", "cruise_speed"),
        ("vehicle: {max_sped: 10.0}\n", "max_sped"),
    ):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(ParamsError, match=problem):
            closed_loop.load(bad)


def test_a_stale_steps_report_names_each_hops_stream_counters():
    from giveway.schemas.v1 import Diagnostics
    from giveway.sim.pipeline import describe_hops

    decider = Diagnostics(
        stamp=12.34,
        service="yield_decider",
        counters={
            "received/prediction/objects": 41,
            "published/decision/yield": 40,
            "decisions/yield": 40,
            "ego_sync_timeout": 1,
        },
    )
    text = describe_hops(7, None, {"yield_decider": decider})
    assert text == (
        "decision for seq 7: none; prediction: no diagnostics; yield_decider at 12.3: "
        "ego_sync_timeout=1 published/decision/yield=40 received/prediction/objects=41; "
        "fsm: no diagnostics"
    )
    assert describe_hops(8, "yield", {}).startswith("decision for seq 8: yield; ")


def test_a_bridge_run_starts_its_pipeline_time_after_the_running_pipelines():
    from giveway.sim.bridge_cli import stamp_base_after

    assert stamp_base_after(None, 1000.0) == 0.0  # nobody answering: the simulator's own time
    assert stamp_base_after(123.4, 1000.0) == 1200.0
    assert stamp_base_after(1200.0, 1000.0) == 2200.0


def test_demo_refuses_an_unknown_noise_profile_before_it_starts_anything(capsys):
    import argparse

    from giveway.sim import demo

    parser = argparse.ArgumentParser()
    demo.add_arguments(parser)
    assert demo.run(parser.parse_args(["--noise", "nope"])) == 2
    err = capsys.readouterr().err
    assert "unknown noise profile 'nope'" in err and "mild" in err


def test_the_bridge_tells_the_user_which_latency_their_decider_needs():
    from giveway.sim.bridge_cli import latency_hint

    params = load()
    hint = latency_hint(params, "mild")
    assert hint is not None and "--set perception_latency=0.1" in hint
    assert latency_hint(params, "none") is None
    assert latency_hint(params, "no-such-profile") is None
