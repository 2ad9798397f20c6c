"""The map service as a real process over real Zenoh: latched map for late joiners, queries."""

import json
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import wait_until

from giveway.runtime import Node, RuntimeConfig
from giveway.schemas.v1 import NearestLaneRequest, Pose, RouteRequest
from giveway.services.map import MapParams, load_map

REPO = Path(__file__).resolve().parents[2]
TEE = REPO / "tests" / "data" / "map" / "tee.yaml"

# A separate process that joins after the map was published and rebuilds it.
LATE_SUBSCRIBER = textwrap.dedent(
    """
    import json, sys, threading
    from giveway.runtime import Node, RuntimeConfig
    from giveway.services.map import MapModel

    got, done = {}, threading.Event()

    def keep(name):
        def handler(message, envelope):
            got[name] = message
            if len(got) == 2:
                done.set()
        return handler

    node = Node("map_probe", RuntimeConfig(connect=[sys.argv[1]]))
    node.subscribe("map/lanes", keep("lanes"))
    node.subscribe("map/stop_lines", keep("stops"))
    ok = done.wait(20.0)
    if ok:
        model = MapModel.from_messages(got["lanes"], got["stops"])
        print("REBUILT " + json.dumps({"hash": model.content_hash, "wire_hash": got["lanes"].content_hash,
                                       "lanes": sorted(model.lanes), "stop_lines": len(model.stop_lines)}))
    node.close()
    sys.exit(0 if ok else 3)
    """
)


def _serve(processes, router: str, map_file: Path, *extra: str):
    proc = processes.giveway("map", "serve", str(map_file), "--connect", router, *extra, name="map")
    assert wait_until(lambda: "map_published" in processes.log_of(proc) or proc.poll() is not None, timeout=30)
    assert proc.poll() is None, processes.log_of(proc)
    return proc


EXAMPLE = REPO.parent / "shared" / "maps" / "lanelet2_mapping_example.osm"


@pytest.mark.parametrize("map_file", [TEE, EXAMPLE], ids=["yaml", "lanelet2"])
def test_late_subscriber_process_rebuilds_the_same_map(processes, router, map_file: Path) -> None:
    expected = load_map(map_file, MapParams(lanelet2_origin=(49.0, 8.4)))
    server = _serve(processes, router, map_file, "--origin", "49.0,8.4")
    log = processes.log_of(server)
    # the one-line summary
    assert f"lanes={len(expected.lanes)}" in log and f"stop_lines_yield={expected.counts()['yield']}" in log
    probe = processes.start([sys.executable, "-c", LATE_SUBSCRIBER, router], name="probe")
    assert probe.wait(timeout=40) == 0, processes.log_of(probe)
    line = next(x for x in processes.log_of(probe).splitlines() if x.startswith("REBUILT "))
    rebuilt = json.loads(line.removeprefix("REBUILT "))
    assert rebuilt["hash"] == rebuilt["wire_hash"] == expected.content_hash
    assert rebuilt["lanes"] == sorted(expected.lanes)
    assert rebuilt["stop_lines"] == len(expected.stop_lines) > 0


def test_route_and_nearest_lane_queries(processes, router) -> None:
    _serve(processes, router, TEE)
    with Node("map_client", RuntimeConfig(connect=[router])) as client:
        assert wait_until(lambda: _try_route(client) is not None, timeout=15)
        route = client.query("map/route", RouteRequest(from_lane="side", to_lane="main_far"))
        order = [x for i, x in enumerate(route.lane_ids) if i == 0 or route.lane_ids[i - 1] != x]
        assert order == ["side", "turn_out", "main_far"]
        by_pose = client.query("map/route", RouteRequest(from_pose=Pose(x=10.0, y=-40.0, yaw=1.5708),
                                                         to_pose=Pose(x=50.0, y=0.0, yaw=0.0)))
        assert by_pose.lane_ids[0] == "side" and by_pose.lane_ids[-1] == "main_far"
        near = client.query("map/nearest_lane", NearestLaneRequest(pose=Pose(x=-10.0, y=0.4, yaw=0.0)))
        assert near.lane == "main_w" and near.lateral_offset == pytest.approx(0.4)
        off = client.query("map/nearest_lane", NearestLaneRequest(pose=Pose(x=500.0, y=0.0, yaw=0.0)))
        assert off.lane is None
        with pytest.raises(RuntimeError, match="unknown lane 'nowhere'"):
            client.query("map/route", RouteRequest(from_lane="side", to_lane="nowhere"))
        with pytest.raises(RuntimeError, match="cannot be reached"):
            client.query("map/route", RouteRequest(from_lane="main_far", to_lane="side"))


def _try_route(client: Node):
    try:
        return client.query("map/route", RouteRequest(from_lane="side", to_lane="main_far"), timeout=1.0)
    except (TimeoutError, RuntimeError):
        return None


def test_map_warnings_are_on_diagnostics(processes, router, tmp_path: Path) -> None:
    dangling = tmp_path / "dangling.yaml"
    dangling.write_text("lanes: [{id: a, centerline: [[0, 0], [5, 0]], successors: [ghost]}]\n")
    _serve(processes, router, dangling)
    seen: list = []
    with Node("diag_probe", RuntimeConfig(connect=[router])) as probe:
        probe.subscribe_diagnostics(lambda m, env: seen.append(m) if m.service == "map" else None)
        assert wait_until(lambda: bool(seen), timeout=15)
    assert "lane a refers to unknown lane ghost; reference dropped" in seen[-1].warnings


def test_a_map_that_fails_to_load_never_starts_the_node(processes, router, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("lanes: [")
    proc = processes.giveway("map", "serve", str(bad), "--connect", router, name="map_bad")
    assert proc.wait(timeout=30) == 2
    out = processes.log_of(proc)
    lines = out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"giveway map: error: {bad} is not valid YAML")
    assert "Traceback" not in out and "running" not in out
