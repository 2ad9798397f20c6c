"""Map core on hand-written YAML maps: waypoints, stop lines, hashing, routing, nearest lane."""

from pathlib import Path

import numpy as np
import pytest

from giveway.schemas import decode, encode
from giveway.schemas.v1 import MapLanes, StopLines
from giveway.services.map import (
    MapLoadError,
    MapModel,
    MapParams,
    RouteError,
    ego_route,
    load_map,
    nearest_lane,
    route_lanes,
    route_poses,
)
from giveway.services.map.params import Routing

DATA = Path(__file__).parents[1] / "data" / "map"
TEE = DATA / "tee.yaml"


@pytest.fixture(scope="module")
def tee() -> MapModel:
    return load_map(TEE)


def test_waypoints_are_resampled_at_most_the_spacing_and_keep_the_centerline(tee: MapModel) -> None:
    for spacing in (1.0, 0.5):
        model = load_map(TEE, MapParams(waypoint_spacing=spacing))
        for lane in model.lanes.values():
            steps = np.hypot(*np.diff(lane.waypoints[:, :2], axis=0).T)
            assert steps.max() <= spacing + 1e-9
    turn = tee.lanes["turn_out"]
    # The corner vertices of the centerline survive, so the length is the centerline's own.
    assert turn.length == pytest.approx(3 + np.hypot(3, 3) + 7)
    assert np.allclose(turn.waypoints[0, :2], (10, -6)) and np.allclose(turn.waypoints[-1, :2], (20, 0))
    assert turn.waypoints[0, 2] == pytest.approx(np.pi / 2)
    assert turn.is_junction and not tee.lanes["side"].is_junction


def test_relations_speed_width_defaults(tee: MapModel) -> None:
    main = tee.lanes["main_w"]
    assert main.successors == ("main_e", "turn_in")
    assert tee.lanes["main_far"].predecessors == ("main_e", "turn_out")
    assert main.left == "main_w_l" and tee.lanes["main_w_l"].right == "main_w"
    assert tee.lanes["side"].speed_limit == 8.3
    defaults = MapParams()
    assert tee.lanes["main_e"].speed_limit == defaults.default_speed_limit
    assert tee.lanes["main_e"].width == defaults.default_lane_width


def test_stop_lines_sit_where_the_map_says(tee: MapModel) -> None:
    lines = {s.id: s for s in tee.stop_lines}
    side = lines["stop:side"]
    assert side.kind == "yield" and side.source == "sign_de205"
    assert side.pose == pytest.approx((10.0, -6.0, np.pi / 2))
    assert side.right_of_way_lanes == ("main_w", "main_e", "main_far")
    walk = lines["crosswalk_stop"]
    assert walk.kind == "stop" and walk.pose == pytest.approx((-20.0, 0.0, 0.0))
    assert tee.counts() == {"yield": 1, "stop": 1, "traffic_light": 0, "all_way_stop": 0}


def test_messages_roundtrip_through_the_wire_with_the_same_hash(tee: MapModel) -> None:
    lanes, stops = tee.to_messages()
    assert lanes.content_hash == stops.content_hash == tee.content_hash
    assert len(lanes.content_hash) == 64
    lanes2 = decode(encode(lanes, seq=1, source="t"), MapLanes)
    stops2 = decode(encode(stops, seq=1, source="t"), StopLines)
    rebuilt = MapModel.from_messages(lanes2, stops2)
    assert rebuilt.content_hash == tee.content_hash
    assert rebuilt.lanes.keys() == tee.lanes.keys()
    assert route_lanes(rebuilt, "side", "main_far") == route_lanes(tee, "side", "main_far")


def test_hash_changes_with_the_content(tee: MapModel) -> None:
    other = load_map(TEE, MapParams(waypoint_spacing=0.5))
    assert other.content_hash != tee.content_hash
    assert load_map(TEE).content_hash == tee.content_hash  # stable across loads


def test_from_messages_rejects_a_mismatched_pair(tee: MapModel, tmp_path: Path) -> None:
    lanes, _ = tee.to_messages()
    other = tmp_path / "other.yaml"
    other.write_text("lanes: [{id: a, centerline: [[0, 0], [5, 0]]}]\n")
    _, foreign_stops = load_map(other).to_messages()
    with pytest.raises(MapLoadError, match="different maps"):
        MapModel.from_messages(lanes, foreign_stops)


def test_route_prefers_the_cheapest_sequence_and_uses_lane_changes(tee: MapModel) -> None:
    assert route_lanes(tee, "side", "main_far") == ["side", "turn_out", "main_far"]
    assert route_lanes(tee, "main_w_l", "side_out") == ["main_w_l", "main_w", "turn_in", "side_out"]
    with pytest.raises(RouteError, match="cannot be reached"):
        route_lanes(tee, "main_w_l", "side_out", Routing(lane_changes=False))
    with pytest.raises(RouteError, match="unknown lane"):
        route_lanes(tee, "side", "nowhere")
    with pytest.raises(RouteError, match="cannot be reached"):
        route_lanes(tee, "main_far", "side")


def test_ego_route_is_continuous_with_lane_ids_and_arc_length(tee: MapModel) -> None:
    route = ego_route(tee, ["side", "turn_out", "main_far"])
    wp = np.array(route.waypoints)
    steps = np.hypot(*np.diff(wp[:, :2], axis=0).T)
    assert steps.max() <= 1.0 + 1e-9 and steps.min() > 1e-6  # no duplicated joint points
    assert route.arc_length[0] == 0.0
    assert route.arc_length[-1] == pytest.approx(44 + tee.lanes["turn_out"].length + 40)
    assert route.lane_ids[0] == "side" and route.lane_ids[-1] == "main_far"
    assert "turn_out" in route.lane_ids
    # lane ids change only forward along the route
    order = [lid for i, lid in enumerate(route.lane_ids) if i == 0 or route.lane_ids[i - 1] != lid]
    assert order == ["side", "turn_out", "main_far"]


def test_lane_change_route_joins_the_neighbour_half_way(tee: MapModel) -> None:
    route = ego_route(tee, ["main_w_l", "main_w", "turn_in"], end_s=5.0)
    assert route.waypoints[-1][:2] == pytest.approx(tee.lanes["turn_in"].waypoints[5, :2])
    # end_s counts along the last lane from its start, also when the route changed onto it
    changed = ego_route(tee, ["main_w_l", "main_w"], start_s=10.0, end_s=40.0)
    assert changed.waypoints[0][:2] == pytest.approx((-50.0, 3.5))
    assert changed.waypoints[-1][:2] == pytest.approx((-20.0, 0.0))
    wp = np.array(route.waypoints)
    change = route.lane_ids.index("main_w")
    assert wp[change - 1, 1] == pytest.approx(3.5) and wp[change, 1] == pytest.approx(0.0)
    assert wp[change, 0] == pytest.approx(-30.0, abs=1.0)


def test_nearest_lane_picks_the_aligned_lane() -> None:
    model = load_map(TEE)
    match = nearest_lane(model, -10.0, 0.4, 0.05)
    assert match is not None and match.lane == "main_w"
    assert match.lateral_offset == pytest.approx(0.4) and match.arc_length == pytest.approx(50.0)
    # facing the other way: no lane of this map goes west there
    assert nearest_lane(model, -10.0, 0.4, np.pi) is None
    assert nearest_lane(model, -10.0, 30.0, 0.0) is None
    # on the side road going south the outbound lane matches, going north the inbound one
    assert nearest_lane(model, 10.2, -30.0, -np.pi / 2).lane == "side_out"
    assert nearest_lane(model, 10.2, -30.0, np.pi / 2).lane == "side"


def test_route_between_poses_starts_and_ends_at_the_poses(tee: MapModel) -> None:
    route = route_poses(tee, (10.3, -40.25, np.pi / 2), (50.25, 0.2, 0.0))
    assert route.lane_ids[0] == "side" and route.lane_ids[-1] == "main_far"
    # begins and ends at the poses' foot points on their lanes
    assert route.waypoints[0] == pytest.approx((10.0, -40.25, np.pi / 2))
    assert route.waypoints[-1] == pytest.approx((50.25, 0.0, 0.0))
    assert route.arc_length[-1] == pytest.approx(34.25 + tee.lanes["turn_out"].length + 30.25)
    same = route_poses(tee, (-50.0, 0.0, 0.0), (-20.5, 0.0, 0.0))
    assert set(same.lane_ids) == {"main_w"}
    assert same.arc_length[-1] == pytest.approx(29.5)
    stub = route_poses(tee, (-20.0, 0.0, 0.0), (-20.0, 0.0, 0.0))
    assert len(stub.waypoints) == 2 and stub.arc_length[-1] == pytest.approx(0.0, abs=1e-2)
    with pytest.raises(RouteError, match="start pose is not on any lane"):
        route_poses(tee, (500.0, 500.0, 0.0), (50.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("lanes: [{id: a, centerline: [[0, 0]]}]", "centerline"),
        ("lanes: [{id: a, centerline: [[0, 0], [0, 0]]}]", "two distinct points"),
        ("lanes: [{id: a, centerline: [[0, 0], [5, 0]]}, {id: a, centerline: [[0, 1], [5, 1]]}]", "repeat"),
        ("lanes: [{id: a, centerline: [[0, 0], [5, 0]]}]\nstop_lines: [{lane: b, kind: yield}]", "unknown lane"),
        ("lanes: [{id: a, centerline: [[0, 0], [5, 0]]}]\nstop_lines: [{lane: a, kind: maybe}]", "kind"),
        ("lanes: [{id: a, centerline: [[0, 0], [5, 0]], colour: red}]", "colour"),
        ("lanes: [", "not valid YAML"),
        ("lanes: []", "lanes"),
    ],
)
def test_bad_yaml_maps_give_specific_errors(tmp_path: Path, text: str, problem: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(MapLoadError, match=problem):
        load_map(path)


def test_dangling_references_load_with_warnings(tmp_path: Path) -> None:
    path = tmp_path / "dangling.yaml"
    path.write_text("lanes: [{id: a, centerline: [[0, 0], [5, 0]], successors: [ghost]}]\n")
    model = load_map(path)
    assert model.lanes["a"].successors == ()
    assert model.warnings == ["lane a refers to unknown lane ghost; reference dropped"]


def test_unknown_format_and_missing_file() -> None:
    with pytest.raises(MapLoadError, match="unknown map format"):
        load_map(DATA / "tee.txt")
    with pytest.raises(MapLoadError, match="does not exist"):
        load_map(DATA / "absent.yaml")


def _tee_with(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "tee_links.yaml"
    path.write_text(
        TEE.read_text().replace("    right_of_way_lanes: [main_w, main_e, main_far]\n",
                                "    right_of_way_lanes: [main_w, main_e, main_far]\n" + extra)
    )
    return path


def test_a_yaml_stop_line_names_the_links_it_binds_and_their_priority_lanes(tmp_path: Path) -> None:
    model = load_map(_tee_with(tmp_path, "    yield_links: [turn_out]\n"
                                         "    right_of_way_by_link: {turn_out: [main_w, ghost]}\n"))
    line = next(s for s in model.stop_lines if s.lane == "side")
    assert line.yield_links == ("turn_out",) and line.right_of_way_by_link == (("turn_out", ("main_w",)),)
    assert model.warnings == ["stop line stop:side refers to unknown lane ghost; reference dropped"]
    _, stops = model.to_messages()
    sent = next(s for s in stops.stop_lines if s.lane == "side")
    assert sent.yield_links == ["turn_out"] and sent.right_of_way_by_link == {"turn_out": ["main_w"]}
    assert stops.content_hash != load_map(TEE).to_messages()[1].content_hash


@pytest.mark.parametrize("extra", ["    yield_links: [main_e]\n", "    right_of_way_by_link: {side_out: [main_w]}\n"])
def test_a_yaml_stop_line_link_must_leave_its_lane(tmp_path: Path, extra: str) -> None:
    with pytest.raises(MapLoadError, match="not successors of lane side"):
        load_map(_tee_with(tmp_path, extra))
