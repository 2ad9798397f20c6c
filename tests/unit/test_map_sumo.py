"""SUMO loader on networks netconvert builds at test time, checked against sumolib's link states."""

import subprocess
from pathlib import Path

import numpy as np
import pytest
import sumolib

from giveway.services.map import MapModel, MapParams, ego_route, load_map, route_lanes
from giveway.services.map.sumo_loader import MINOR_STATES

DATA = Path(__file__).parents[1] / "data" / "map"
NETWORKS = ("crossroads", "tjunction", "roundabout", "onramp")


def build_net(name: str, out_dir: Path) -> Path:
    out = out_dir / f"{name}.net.xml"
    cmd = ["netconvert", "--node-files", str(DATA / f"{name}.nod.xml"), "--edge-files", str(DATA / f"{name}.edg.xml"),
           "--no-turnarounds", "--roundabouts.guess", "--output-file", str(out)]
    if (DATA / f"{name}.con.xml").exists():
        cmd += ["--connection-files", str(DATA / f"{name}.con.xml")]
    subprocess.run(cmd, check=True, capture_output=True, timeout=60)
    return out


@pytest.fixture(scope="module")
def nets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("nets")
    return {name: build_net(name, out) for name in (*NETWORKS, "straight")}


@pytest.fixture(scope="module")
def models(nets: dict[str, Path]) -> dict[str, MapModel]:
    return {name: load_map(path) for name, path in nets.items()}


def _link_states(net_path: Path) -> dict[str, set[str]]:
    """Link states of every normal (non-internal) lane that has links, read by sumolib."""
    net = sumolib.net.readNet(str(net_path), withInternal=True)
    states: dict[str, set[str]] = {}
    for edge in net.getEdges(withInternal=False):
        for lane in edge.getLanes():
            got = {c.getState() for c in lane.getOutgoing()}
            if got:
                states[lane.getID()] = got
    return states


@pytest.mark.parametrize("name", NETWORKS)
def test_every_minor_approach_gets_a_line_and_no_major_one(name: str, nets, models) -> None:
    model = models[name]
    lines = {s.lane: s for s in model.stop_lines}
    states = _link_states(nets[name])
    minor = {lane for lane, st in states.items() if st & set(MINOR_STATES)}
    assert minor, "each test network has at least one approach that gives way"
    assert set(lines) == minor
    for lane, st in states.items():
        if lane in lines:
            assert lines[lane].kind == ("stop" if "s" in st else "all_way_stop" if "w" in st else "yield")
            assert lines[lane].id == f"stop:{lane}" and lines[lane].source == lane
        else:
            assert st <= {"M", "="}, f"{lane} has links {st} but no stop line"


def test_expected_yield_approaches(models) -> None:
    yields = {name: {s.lane for s in m.stop_lines if s.kind == "yield"} for name, m in models.items()}
    assert {"NC_0", "SC_0"} <= yields["crossroads"]
    assert "ST_0" in yields["tjunction"]
    assert yields["roundabout"] == {"inN_0", "inS_0", "inE_0", "inW_0"}
    assert yields["onramp"] == {"ramp_0"}
    ring = [k for k in models["roundabout"].lanes if k.startswith("ring")]
    assert ring and not set(ring) & yields["roundabout"]


@pytest.mark.parametrize("name", NETWORKS)
def test_shapes_ids_and_junction_lanes_follow_sumolib_exactly(name: str, nets, models) -> None:
    net = sumolib.net.readNet(str(nets[name]), withInternal=True)
    model = models[name]
    sumo_ids = {lane.getID() for e in net.getEdges(withInternal=True) for lane in e.getLanes()}
    assert set(model.lanes) == sumo_ids
    for e in net.getEdges(withInternal=True):
        for lane in e.getLanes():
            ours = model.lanes[lane.getID()]
            shape = np.array(lane.getShape())[:, :2]
            assert ours.is_junction == lane.getID().startswith(":")
            # every vertex of the SUMO shape is a waypoint, unchanged (no offset, no projection)
            for vertex in shape:
                assert np.min(np.hypot(*(ours.waypoints[:, :2] - vertex).T)) < 1e-9
            assert ours.speed_limit == pytest.approx(lane.getSpeed())
            assert ours.width == pytest.approx(lane.getWidth())
            expected = [c.getViaLaneID() or c.getToLane().getID() for c in lane.getOutgoing()]
            assert list(ours.successors) == list(dict.fromkeys(expected))


def test_stop_line_pose_is_the_end_of_the_incoming_lane(nets, models) -> None:
    net = sumolib.net.readNet(str(nets["tjunction"]), withInternal=True)
    line = next(s for s in models["tjunction"].stop_lines if s.lane == "ST_0")
    shape = np.array(net.getLane("ST_0").getShape())
    d = shape[-1] - shape[-2]
    assert line.pose == pytest.approx((shape[-1, 0], shape[-1, 1], np.arctan2(d[1], d[0])))


def test_route_through_a_junction_goes_via_internal_lanes(models) -> None:
    model = models["crossroads"]
    lanes = route_lanes(model, "SC_0", "CE_0")
    assert lanes[0] == "SC_0" and lanes[-1] == "CE_0"
    assert all(model.lanes[x].is_junction for x in lanes[1:-1]) and len(lanes) >= 3
    route = ego_route(model, lanes)
    assert route.arc_length[-1] == pytest.approx(sum(model.lanes[x].length for x in lanes), rel=1e-6)
    left_turn = route_lanes(model, "WC_0", "CN_0")
    assert len(left_turn) == 4  # the left turn waits at an internal junction: two internal lanes


def test_roundabout_route_circulates_the_ring(models) -> None:
    model = models["roundabout"]
    lanes = route_lanes(model, "inS_0", "outW_0")
    assert any(x.startswith("ring") for x in lanes)
    assert lanes[0] == "inS_0" and lanes[-1] == "outW_0"


def test_onramp_main_lanes_are_neighbours(models) -> None:
    model = models["onramp"]
    assert model.lanes["main_in_0"].left == "main_in_1"
    assert model.lanes["main_in_1"].right == "main_in_0"
    assert model.lanes["main_in_1"].left is None


def test_network_without_junctions_loads_with_a_warning(models) -> None:
    model = models["straight"]
    assert model.stop_lines == []
    assert any("no junctions" in w for w in model.warnings)
    assert set(model.lanes) == {"AB_0", "AB_1"}


def test_waypoint_spacing_parameter_applies(nets) -> None:
    model = load_map(nets["onramp"], MapParams(waypoint_spacing=0.25))
    steps = np.hypot(*np.diff(model.lanes["main_in_0"].waypoints[:, :2], axis=0).T)
    assert steps.max() <= 0.25 + 1e-9


@pytest.mark.parametrize("name", NETWORKS)
def test_a_line_names_exactly_the_links_that_give_way(name: str, nets, models) -> None:
    net = sumolib.net.readNet(str(nets[name]), withInternal=True)
    for line in models[name].stop_lines:
        conns = net.getLane(line.lane).getOutgoing()
        minor = {c.getViaLaneID() or c.getToLane().getID() for c in conns if c.getState() in MINOR_STATES}
        every = {c.getViaLaneID() or c.getToLane().getID() for c in conns}
        if minor == every:
            assert line.yield_links is None, f"{line.id}: every link gives way, the line must apply to all"
        else:
            # A main-road lane whose turn gives way: going straight on must not meet this line.
            assert set(line.yield_links) == minor, line.id


def _priority_by_link_from_xml(net_path: Path) -> dict[str, dict[str, set[str]]]:
    """Per incoming lane and per minor link of it (keyed by the link's via lane), the incoming
    lanes of the links it waits for, read from the network file itself: a junction's links
    are numbered through its ``incLanes`` in order, each lane's connections in file order,
    and bit j from the right of ``<request index=i response>`` says that link i waits for
    link j."""
    import xml.etree.ElementTree as ET

    root = ET.parse(net_path).getroot()
    conns: dict[str, list] = {}
    for c in root.iter("connection"):
        if not c.get("from", "").startswith(":"):
            conns.setdefault(f"{c.get('from')}_{c.get('fromLane')}", []).append(c)
    out: dict[str, dict[str, set[str]]] = {}
    for junction in root.iter("junction"):
        if junction.get("type") in ("internal", "dead_end"):
            continue
        incoming = (junction.get("incLanes") or "").split()
        links = [(lane, c) for lane in incoming for c in conns.get(lane, [])]
        for request in junction.iter("request"):
            i, response = int(request.get("index")), request.get("response")
            lane, conn = links[i]
            if conn.get("state") in MINOR_STATES:
                waits = {links[j][0] for j, bit in enumerate(reversed(response)) if bit == "1"}
                out.setdefault(lane, {}).setdefault(conn.get("via"), set()).update(waits)
    return out


def _priority_from_xml(net_path: Path) -> dict[str, set[str]]:
    """The same per incoming lane: what any of its minor links waits for."""
    return {lane: set().union(*by_link.values()) for lane, by_link in _priority_by_link_from_xml(net_path).items()}


@pytest.mark.parametrize("name", NETWORKS)
def test_a_line_names_the_lanes_its_junction_lets_go_first(name: str, nets, models) -> None:
    expected = _priority_from_xml(nets[name])
    assert any(expected.values())
    for line in models[name].stop_lines:
        assert set(line.right_of_way_lanes or ()) == expected.get(line.lane, set()), line.id


@pytest.mark.parametrize("name", NETWORKS)
def test_a_line_names_the_lanes_going_first_per_link(name: str, nets, models) -> None:
    expected = _priority_by_link_from_xml(nets[name])
    for line in models[name].stop_lines:
        got = {link: set(lanes) for link, lanes in line.right_of_way_by_link or ()}
        assert got == expected.get(line.lane, {}), line.id
        assert set().union(*got.values()) == set(line.right_of_way_lanes or ()), line.id


def test_a_minor_roads_straight_link_does_not_wait_for_the_oncoming_minor_road(models, nets) -> None:
    net = sumolib.net.readNet(str(nets["crossroads"]), withInternal=True)
    line = next(s for s in models["crossroads"].stop_lines if s.lane == "SC_0")
    via = {c.getDirection(): c.getViaLaneID() for c in net.getLane("SC_0").getOutgoing()}
    by_link = dict(line.right_of_way_by_link)
    assert "NC_0" in line.right_of_way_lanes
    assert "NC_0" in by_link[via["l"]] and "NC_0" not in by_link[via["s"]]
    assert {"WC_0", "EC_0"} <= set(by_link[via["s"]])


def test_roundabout_entries_give_way_to_the_ring_only(models) -> None:
    for line in models["roundabout"].stop_lines:
        assert line.right_of_way_lanes and all(lane.startswith("ring") for lane in line.right_of_way_lanes), line.id
