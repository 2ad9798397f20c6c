"""`giveway map inspect|route` as a user runs them: output, exit codes, one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = Path(__file__).parents[2].parent / "shared" / "maps" / "lanelet2_mapping_example.osm"
DATA = REPO / "tests" / "data" / "map"


def giveway(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "giveway.cli", *args], capture_output=True, text=True,
                          timeout=120, cwd=REPO)


def test_inspect_json_on_the_lanelet2_example() -> None:
    done = giveway("map", "inspect", str(EXAMPLE), "--origin", "49.0,8.4", "--json")
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert {"lanes", "stop_lines", "yield_stop_lines", "warnings"} <= doc.keys()
    assert isinstance(doc["lanes"], int) and doc["lanes"] > 300
    assert set(doc["stop_lines"]) == {"yield", "stop", "traffic_light", "all_way_stop"}
    assert doc["stop_lines"]["traffic_light"] > 0
    pairs = {(s["lane"], s["source"]) for s in doc["yield_stop_lines"]}
    assert pairs == {("45134", "45236"), ("45136", "45236"), ("45014", "45230"), ("45016", "45230")}
    assert all(isinstance(w, str) for w in doc["warnings"])


def test_inspect_png_writes_a_picture(tmp_path: Path) -> None:
    out = tmp_path / "map.png"
    done = giveway("map", "inspect", str(DATA / "tee.yaml"), "--png", str(out))
    assert done.returncode == 0, done.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_route_prints_the_lane_sequence() -> None:
    done = giveway("map", "route", str(DATA / "tee.yaml"), "--from-lane", "side", "--to-lane", "main_far")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["side", "turn_out", "main_far"]


def _bad_osm(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("case", "expect"),
    [
        ("missing", "does not exist"),
        ("malformed", "is not valid XML"),
        ("far_origin", "km from the map's nodes"),
        ("bad_origin", "--origin"),
        ("unknown_lane", "unknown lane 'nope'"),
        ("unknown_format", "unknown map format"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_traceback(tmp_path: Path, case: str, expect: str) -> None:
    osm = str(EXAMPLE)
    args = {
        "missing": ["inspect", str(tmp_path / "absent.osm")],
        "malformed": ["inspect", str(_bad_osm(tmp_path, "cut.osm", EXAMPLE.read_text()[:3000]))],
        "far_origin": ["inspect", osm, "--origin", "40.0,8.4"],
        "bad_origin": ["inspect", osm, "--origin", "north"],
        "unknown_lane": ["route", str(DATA / "tee.yaml"), "--from-lane", "side", "--to-lane", "nope"],
        "unknown_format": ["inspect", str(_bad_osm(tmp_path, "map.txt", "x"))],
    }[case]
    done = giveway("map", *args)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("giveway map: error: ") and expect in lines[0]
    assert "Traceback" not in done.stderr and done.stdout == ""


def test_missing_bound_loads_with_a_warning(tmp_path: Path) -> None:
    broken = EXAMPLE.read_text().replace("<member type='way' ref='43900' role='left' />", "", 1)
    done = giveway("map", "inspect", str(_bad_osm(tmp_path, "nobound.osm", broken)), "--origin", "49.0,8.4", "--json")
    assert done.returncode == 0, done.stderr
    assert any("lanelet 45134: left bound missing" in w for w in json.loads(done.stdout)["warnings"])


def test_network_without_junctions_warns(tmp_path: Path) -> None:
    net = tmp_path / "straight.net.xml"
    subprocess.run(["netconvert", "--node-files", str(DATA / "straight.nod.xml"), "--edge-files",
                    str(DATA / "straight.edg.xml"), "-o", str(net)], check=True, capture_output=True, timeout=60)
    done = giveway("map", "inspect", str(net), "--json")
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["stop_lines"] == {"yield": 0, "stop": 0, "traffic_light": 0, "all_way_stop": 0}
    assert any("no junctions" in w for w in doc["warnings"])
