"""Lanelet2 loader on the Lanelet2 project's example map, checked against the lanelet2 API itself."""

import random
from pathlib import Path

import lanelet2
import lanelet2.traffic_rules as tr
import numpy as np
import pytest
from lanelet2.io import Origin
from lanelet2.projection import UtmProjector

from giveway.services.map import MapLoadError, MapModel, MapParams, load_map, route_lanes
from giveway.services.map.params import Routing

EXAMPLE = Path(__file__).parents[2].parent / "shared" / "maps" / "lanelet2_mapping_example.osm"
ORIGIN = (49.0, 8.4)


@pytest.fixture(scope="module")
def model() -> MapModel:
    return load_map(EXAMPLE, MapParams(lanelet2_origin=ORIGIN))


@pytest.fixture(scope="module")
def reference():
    lmap = lanelet2.io.load(str(EXAMPLE), UtmProjector(Origin(*ORIGIN)))
    rules = tr.create(tr.Locations.Germany, tr.Participants.Vehicle)
    return lmap, rules, lanelet2.routing.RoutingGraph(lmap, rules)


def test_example_map_is_there() -> None:
    assert EXAMPLE.is_file(), f"the Lanelet2 example map belongs at {EXAMPLE} (shared/ beside the repo)"


def test_yield_stop_lines_are_the_right_of_way_elements(model: MapModel) -> None:
    yields = {(s.lane, s.source) for s in model.stop_lines if s.kind == "yield"}
    assert yields == {("45134", "45236"), ("45136", "45236"), ("45014", "45230"), ("45016", "45230")}
    row = next(s for s in model.stop_lines if s.lane == "45014" and s.kind == "yield")
    assert set(row.right_of_way_lanes) == {"45088", "45082", "44972", "44970", "44968"}


def test_counts_match_what_lanelet2_reports(model: MapModel, reference) -> None:
    lmap, rules, _ = reference
    expected = {"yield": 0, "traffic_light": 0}
    passable = 0
    for ll in lmap.laneletLayer:
        passable += rules.canPass(ll) + rules.canPass(ll.invert())
        if not rules.canPass(ll):
            continue
        for reg in ll.regulatoryElements:
            if isinstance(reg, lanelet2.core.RightOfWay) and ll.id in {y.id for y in reg.yieldLanelets()}:
                expected["yield"] += 1
            elif isinstance(reg, lanelet2.core.TrafficLight):
                expected["traffic_light"] += 1
    assert len(model.lanes) == passable
    counts = model.counts()
    assert counts["yield"] == expected["yield"] == 4
    assert counts["traffic_light"] == expected["traffic_light"] > 0
    assert counts["stop"] == counts["all_way_stop"] == 0


def test_traffic_light_stop_lines_lie_on_their_stop_line(model: MapModel, reference) -> None:
    lmap, _, _ = reference
    for s in (s for s in model.stop_lines if s.kind == "traffic_light"):
        line = lmap.regulatoryElementLayer[int(s.source)].stopLine
        pts = np.array([(p.x, p.y) for p in line])
        # the pose is the stop line's crossing with the lane: near the line, on the lane
        seg_d = np.min(np.hypot(pts[:, 0] - s.pose[0], pts[:, 1] - s.pose[1]))
        assert seg_d < 6.0
        lane = model.lanes[s.lane]
        assert np.min(np.hypot(*(lane.waypoints[:, :2] - s.pose[:2]).T)) < 1.0


def test_relations_come_from_the_routing_graph(model: MapModel, reference) -> None:
    lmap, _, graph = reference
    for lane_id in ("45134", "45014", "45100"):
        ll = lmap.laneletLayer[int(lane_id)]
        assert set(model.lanes[lane_id].successors) == {str(x.id) for x in graph.following(ll)}
        assert set(model.lanes[lane_id].predecessors) == {str(x.id) for x in graph.previous(ll)}
    with_left = [k for k, lane in model.lanes.items() if lane.left is not None]
    assert with_left
    for lane_id in with_left[:20]:
        left = graph.left(lmap.laneletLayer[int(lane_id)])
        assert model.lanes[lane_id].left == str(left.id)


def test_lane_geometry_and_speed(model: MapModel, reference) -> None:
    lmap, rules, _ = reference
    lane = model.lanes["45134"]
    ll = lmap.laneletLayer[45134]
    assert lane.length == pytest.approx(lanelet2.geometry.length2d(ll), rel=1e-9)
    assert np.hypot(*np.diff(lane.waypoints[:, :2], axis=0).T).max() <= 1.0 + 1e-9
    assert lane.speed_limit == pytest.approx(rules.speedLimit(ll).speedLimitMPS)
    assert 2.0 < lane.width < 5.0


def test_routes_equal_lanelet2_shortest_path(model: MapModel, reference) -> None:
    lmap, _, graph = reference
    ids = sorted(k for k in model.lanes if not k.endswith("_inv"))
    rng = random.Random(7)
    compared = 0
    while compared < 40:
        a, b = rng.sample(ids, 2)
        theirs = graph.shortestPath(lmap.laneletLayer[int(a)], lmap.laneletLayer[int(b)])
        if theirs is None:
            continue
        assert [x.replace("_inv", "") for x in route_lanes(model, a, b)] == [str(x.id) for x in theirs]
        compared += 1
    assert route_lanes(model, "45100", "45134") == [str(x.id) for x in graph.shortestPath(
        lmap.laneletLayer[45100], lmap.laneletLayer[45134])]


def test_route_without_lane_changes_follows_successors_only(model: MapModel) -> None:
    ids = sorted(model.lanes)
    path = route_lanes(model, ids[0], model.lanes[ids[0]].successors[0], Routing(lane_changes=False))
    assert len(path) == 2


def test_origin_derived_from_the_file_gives_the_same_map_shape(model: MapModel) -> None:
    derived = load_map(EXAMPLE, MapParams())
    assert derived.lanes.keys() == model.lanes.keys()
    a, b = model.lanes["45134"].waypoints, derived.lanes["45134"].waypoints
    # same shape, other offset: the projector origin moved, nothing else
    assert np.allclose(np.diff(a[:, :2], axis=0), np.diff(b[:, :2], axis=0), atol=0.05)
    assert not np.allclose(a[0, :2], b[0, :2], atol=10.0)


def test_wrong_origin_far_away_is_an_error() -> None:
    with pytest.raises(MapLoadError, match=r"origin 40.0,8.4 is \d+ km from the map's nodes"):
        load_map(EXAMPLE, MapParams(lanelet2_origin=(40.0, 8.4)))


def test_missing_bound_drops_the_lanelet_with_a_warning(tmp_path: Path) -> None:
    text = EXAMPLE.read_text()
    broken = text.replace("<member type='way' ref='43900' role='left' />", "", 1)
    assert broken != text
    path = tmp_path / "missing_bound.osm"
    path.write_text(broken)
    model = load_map(path, MapParams(lanelet2_origin=ORIGIN))
    assert "45134" not in model.lanes
    assert any("lanelet 45134: left bound missing" in w for w in model.warnings)
    assert any("45134" in w and "not exactly one left border" in w for w in model.warnings)
    assert {s.lane for s in model.stop_lines if s.kind == "yield"} == {"45136", "45014", "45016"}


def test_regulatory_element_pointing_at_a_missing_member_is_a_warning(tmp_path: Path) -> None:
    text = EXAMPLE.read_text()
    broken = text.replace("<member type='relation' ref='45236' role='regulatory_element' />",
                          "<member type='relation' ref='99999' role='regulatory_element' />", 1)
    path = tmp_path / "missing_member.osm"
    path.write_text(broken)
    model = load_map(path, MapParams(lanelet2_origin=ORIGIN))
    assert any("nonexistent relation 99999" in w for w in model.warnings)


def test_malformed_xml_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "cut.osm"
    path.write_text(EXAMPLE.read_text()[:5000])
    with pytest.raises(MapLoadError, match="not valid XML"):
        load_map(path)


def _tiny_osm(tags: str, node_tags=lambda i: "", extra_rel: str = "") -> str:
    """Two parallel bounds 3 m apart, 20 m long, near the example origin."""
    nodes = []
    for i, (x, y) in enumerate([(0, 0), (20, 0), (0, 3), (20, 3)], start=1):
        lat, lon = 49.0 + y / 111_200.0, 8.4 + x / 73_000.0
        nodes.append(f"<node id='{i}' lat='{lat:.9f}' lon='{lon:.9f}'>{node_tags(i)}</node>")
    return (
        "<?xml version='1.0'?><osm version='0.6'>" + "".join(nodes)
        + "<way id='10'><nd ref='1'/><nd ref='2'/><tag k='type' v='line_thin'/><tag k='subtype' v='solid'/></way>"
        + "<way id='11'><nd ref='3'/><nd ref='4'/><tag k='type' v='line_thin'/><tag k='subtype' v='solid'/></way>"
        + "<way id='12'><nd ref='2'/><nd ref='4'/><tag k='type' v='stop_line'/></way>"
        + "<way id='13'><nd ref='4'/><nd ref='3'/><tag k='type' v='traffic_sign'/><tag k='subtype' v='SIGN'/></way>"
        + "<relation id='20'><member type='way' ref='11' role='left'/><member type='way' ref='10' role='right'/>"
        + f"{extra_rel}<tag k='type' v='lanelet'/><tag k='subtype' v='road'/>{tags}</relation>"
        + "<relation id='30'><member type='way' ref='13' role='refers'/><member type='way' ref='12' role='ref_line'/>"
        + "<tag k='type' v='regulatory_element'/><tag k='subtype' v='traffic_sign'/></relation>"
        + "</osm>"
    )


@pytest.mark.parametrize(("sign", "kind"), [("de205", "yield"), ("de206", "stop"), ("stop_sign", "stop")])
def test_traffic_signs_give_way_and_stop(tmp_path: Path, sign: str, kind: str) -> None:
    path = tmp_path / "sign.osm"
    path.write_text(_tiny_osm("", extra_rel="<member type='relation' ref='30' role='regulatory_element'/>")
                    .replace("SIGN", sign))
    model = load_map(path, MapParams(lanelet2_origin=ORIGIN))
    (line,) = model.stop_lines
    assert (line.kind, line.lane, line.source) == (kind, "20", "30")
    assert line.pose[0] == pytest.approx(20.0, abs=0.3) and line.pose[1] == pytest.approx(1.5, abs=0.3)


def test_autoware_tagging_local_coordinates_and_speed_limit(tmp_path: Path) -> None:
    local = {1: (100, 200), 2: (120, 200), 3: (100, 203), 4: (120, 203)}

    def tags(i: int) -> str:
        x, y = local[i]
        return f"<tag k='local_x' v='{x}'/><tag k='local_y' v='{y}'/><tag k='ele' v='0'/>"

    text = _tiny_osm("<tag k='speed_limit' v='30'/><tag k='turn_direction' v='straight'/>", tags,
                     "<member type='relation' ref='30' role='regulatory_element'/>").replace("SIGN", "stop_sign")
    # Autoware's MGRS maps: the metric local_x/local_y are the map frame, not the projected lat/lon.
    path = tmp_path / "lanelet2_map.osm"
    path.write_text(text)
    model = load_map(path)
    lane = model.lanes["20"]
    assert lane.waypoints[0, :2] == pytest.approx((100.0, 201.5))
    assert lane.speed_limit == pytest.approx(30 / 3.6)
    assert lane.is_junction
    assert model.stop_lines[0].kind == "stop"


def test_all_way_stop_lines_per_lanelet() -> None:
    # Two approaches of an all-way stop, written by lanelet2.io.write around origin 49.0, 8.4.
    model = load_map(Path(__file__).parents[1] / "data" / "map" / "all_way_stop.osm", MapParams(lanelet2_origin=ORIGIN))
    lines = {s.lane: s for s in model.stop_lines}
    assert {s.kind for s in lines.values()} == {"all_way_stop"} and set(lines) == {"1000", "1007"}
    assert {s.source for s in lines.values()} == {"1020"}
    assert lines["1000"].pose[:2] == pytest.approx((19.0, 0.0), abs=0.05)
    assert lines["1007"].pose[:2] == pytest.approx((23.0, -3.0), abs=0.05)
