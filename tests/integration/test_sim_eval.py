"""`giveway eval` with the baselines: JSON shape, re-judging SUMO's own files, reproducibility, a user's network."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIELDS = {
    "episodes",
    "success_ratio",
    "collisions",
    "conflicts",
    "disturbances",
    "deadlocks",
    "unnecessary_stops",
    "mean_time_through_s",
    "per_scenario",
    "per_episode",
}


def giveway(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    done = subprocess.run(
        [sys.executable, "-m", "giveway.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=REPO,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def rejudge(keep: Path, policy: str, ttc: float, drac: float, pet: float) -> tuple[int, int]:
    """Collisions (episodes) and serious conflicts straight from SUMO's XML, without giveway's code."""
    collisions = conflicts = 0
    for f in keep.glob(f"{policy}_*.collision.xml"):
        root = ET.parse(f).getroot()
        collisions += any(
            "ego" in (c.get("collider"), c.get("victim")) for c in root.iter("collision")
        )
    for f in keep.glob(f"{policy}_*.ssm.xml"):
        for c in ET.parse(f).getroot().iter("conflict"):
            raw = [c.find(tag).get("value") for tag in ("minTTC", "maxDRAC", "PET")]
            if c.find("minTTC").get("type") == "111":  # SSM's COLLISION type: no TTC reading
                raw[0] = "NA"
            t, d, p = (None if v == "NA" else float(v) for v in raw)
            conflicts += (
                (t is not None and t < ttc)
                or (d is not None and d > drac)
                or (p is not None and p < pet)
            )
    return collisions, conflicts


@pytest.mark.slow
def test_suite_with_baselines_is_rejudgeable_and_reproducible(tmp_path: Path):
    keep = tmp_path / "keep"
    out1, out2 = tmp_path / "a.json", tmp_path / "b.json"
    args = [
        "eval",
        "--suite",
        "standard",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--policy",
        "never-yield,always-stop,sumo",
        "--workdir",
        str(tmp_path / "w"),
    ]
    giveway(
        *args,
        "--json",
        str(out1),
        "--keep-sumo-output",
        str(keep),
        "--report",
        str(tmp_path / "rep"),
    )
    giveway(*args, "--json", str(out2))
    assert out1.read_text() == out2.read_text(), "same seed must give the same JSON"
    data = json.loads(out1.read_text())
    assert set(data["policies"]) == {"never-yield", "always-stop", "sumo"}
    for policy, p in data["policies"].items():
        assert FIELDS <= set(p)
        assert p["episodes"] == 12 and len(p["per_episode"]) == 12
        assert len(p["per_scenario"]) == 6
        assert len(list(keep.glob(f"{policy}_*.ssm.xml"))) == 12
        assert len(list(keep.glob(f"{policy}_*.tripinfo.xml"))) == 12
        assert rejudge(keep, policy, 1.5, 4.5, 1.0) == (p["collisions"], p["conflicts"])
    # never yielding must cost something on the suite that SUMO's own driver avoids
    never, sumo = data["policies"]["never-yield"], data["policies"]["sumo"]
    assert never["success_ratio"] < sumo["success_ratio"]
    assert (tmp_path / "rep" / "report.md").read_text().count("| sumo |") == 7


NODES = """<nodes>
  <node id="a" x="-120" y="-40" type="dead_end"/> <node id="j" x="0" y="0" type="priority"/>
  <node id="b" x="130" y="25" type="dead_end"/> <node id="m" x="-30" y="-140" type="dead_end"/>
  <node id="n" x="60" y="110" type="dead_end"/>
</nodes>"""
EDGES = """<edges>
  <edge id="aj" from="a" to="j" priority="5" numLanes="2" speed="16.0"/>
  <edge id="jb" from="j" to="b" priority="5" numLanes="2" speed="16.0"/>
  <edge id="bj" from="b" to="j" priority="5" numLanes="2" speed="16.0"/>
  <edge id="ja" from="j" to="a" priority="5" numLanes="2" speed="16.0"/>
  <edge id="mj" from="m" to="j" priority="1" numLanes="1" speed="10.0"/>
  <edge id="jn" from="j" to="n" priority="1" numLanes="1" speed="10.0"/>
</edges>"""
ROUTES = """<routes>
  <vType id="truck" vClass="truck" length="9.0" width="2.5" accel="1.2" decel="4.0"/>
  <vType id="hatch" length="3.8" width="1.7"/>
  <flow id="east" type="hatch" begin="0" end="200" vehsPerHour="500" from="aj" to="jb" departLane="best"/>
  <flow id="west" type="truck" begin="0" end="200" vehsPerHour="200" from="bj" to="ja" departLane="best"/>
  <vehicle id="me" type="hatch" depart="5"><route edges="mj jn"/></vehicle>
</routes>"""


@pytest.mark.slow
def test_a_network_nobody_tuned_for_runs_through_net_routes_ego(tmp_path: Path):
    (tmp_path / "y.nod.xml").write_text(NODES)
    (tmp_path / "y.edg.xml").write_text(EDGES)
    subprocess.run(
        [
            "netconvert",
            "-n",
            str(tmp_path / "y.nod.xml"),
            "-e",
            str(tmp_path / "y.edg.xml"),
            "-o",
            str(tmp_path / "y.net.xml"),
            "--no-warnings",
        ],
        check=True,
        capture_output=True,
    )
    (tmp_path / "y.rou.xml").write_text(ROUTES)
    out = tmp_path / "y.json"
    giveway(
        "eval",
        "--net",
        str(tmp_path / "y.net.xml"),
        "--routes",
        str(tmp_path / "y.rou.xml"),
        "--ego",
        "me",
        "--episodes",
        "2",
        "--policy",
        "sumo,never-yield,always-stop",
        "--json",
        str(out),
        "--workdir",
        str(tmp_path / "w"),
    )
    data = json.loads(out.read_text())
    for p in data["policies"].values():
        assert p["episodes"] == 2
        for ep in p["per_episode"]:
            assert (
                ep["scenario"] == "y" and ep["note"] == ""
            )  # ego was inserted and the episode ended normally
    departs = {ep["ego_depart"] for ep in data["policies"]["sumo"]["per_episode"]}
    assert len(departs) == 2 and all(5.0 <= d <= 65.0 for d in departs)
    verdict = tmp_path / "b.json"
    giveway(
        "bridge",
        "--net",
        str(tmp_path / "y.net.xml"),
        "--routes",
        str(tmp_path / "y.rou.xml"),
        "--ego",
        "me",
        "--policy",
        "always-stop",
        "--json",
        str(verdict),
        "--quiet",
    )
    body = json.loads(verdict.read_text())
    assert set(body) == {"success", "verdict"} and body["verdict"]["policy"] == "always-stop"
