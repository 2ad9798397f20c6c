"""Generated give-way areas: every family builds a valid network for any seed, ego's route is
connected and gives way, the streams drive on it, names are reproducible, train and test never
share a scenario."""

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import sumolib
from hypothesis import given, settings
from hypothesis import strategies as st

from giveway.sim import generator, scenarios
from giveway.sim.route import lane_route
from giveway.sim.runner import report, summarize
from giveway.sim.scenario_cli import _draw

SEEDS = st.integers(min_value=0, max_value=10**6)


def _checked(name: str, workdir: Path) -> scenarios.Scenario:
    sc = scenarios.build(name, workdir, 1000)
    net = sumolib.net.readNet(str(sc.net), withInternal=True)
    lay = generator.layout(name)
    first = lay.ego_edges[0]
    lane = f"{first}_{0 if lay.ego_lane == 'best' else lay.ego_lane}"
    route = lane_route(net, list(lay.ego_edges), lane)  # raises when not connected
    assert route.areas, f"{name}: ego never gives way"
    assert route.areas[0].foe_edges, f"{name}: nobody has priority over ego"
    if lay.ego_lane != "best":  # ego drives from its lane straight into the area
        assert route.lanes[0] == lane, f"{name}: ego's lane {lane} does not lead on"
    for stream in lay.streams:
        lane_route(net, list(stream.edges), f"{stream.edges[0]}_{0 if stream.lane == 'best' else stream.lane}")
    ids = [v.get("id") for v in ET.parse(sc.routes).getroot().iter("vehicle")]
    assert "ego" in ids and len(ids) > 5
    return sc


@pytest.mark.parametrize("family", list(generator.FAMILIES))
@settings(max_examples=6, deadline=None)
@given(seed=SEEDS)
def test_every_family_builds_a_connected_yielding_network_for_any_seed(family, seed, tmp_path_factory):
    _checked(f"{family}:{seed}", tmp_path_factory.mktemp("gen"))


@pytest.mark.parametrize("family", list(generator.FAMILIES))
def test_every_family_draws(family, tmp_path: Path):
    sc = _checked(f"{family}:{generator.TEST_SEEDS}", tmp_path)
    png = tmp_path / "n.png"
    _draw(sc, png)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_a_name_is_reproducible_and_episodes_draw_their_own_traffic(tmp_path: Path):
    a = scenarios.build("roundabout:5", tmp_path / "a", 1000)
    b = scenarios.build("roundabout:5", tmp_path / "b", 1000)

    def inputs(sc: scenarios.Scenario) -> list[bytes]:  # what netconvert reads (its output is stamped)
        return [p.read_bytes() for k in ("nod", "edg", "con") for p in sc.net.parent.glob(f"*.{k}.xml")]

    assert inputs(a) == inputs(b) and a.routes.read_text() == b.routes.read_text()
    assert a.sumo_seed == b.sumo_seed and a.density == b.density
    c = scenarios.build("roundabout:5", tmp_path / "a", 1001)
    assert c.routes.read_text() != a.routes.read_text()
    assert inputs(scenarios.build("roundabout:6", tmp_path / "c", 1000)) != inputs(a)
    assert a.stem == "roundabout_5" and ":" not in a.net.name


def test_train_and_test_never_share_a_scenario_and_families_have_equal_shares():
    train = scenarios.names("generated-train")
    test = scenarios.names("generated-test")
    assert len(test) >= 300 and not set(train) & set(test)
    assert {generator.parse(n).split for n in train} == {"train"}
    assert {generator.parse(n).split for n in test} == {"test"}
    for names in (train, test):
        counts = {f: sum(n.startswith(f + ":") for n in names) for f in generator.FAMILIES}
        assert len(set(counts.values())) == 1, counts
    assert scenarios.names("generated-test", 2)[:6] == tuple(f"{f}:{generator.TEST_SEEDS}" for f in generator.FAMILIES)
    assert len(scenarios.names("generated-test", 2)) == 12
    assert scenarios.names("on_ramp:3, roundabout,u_turn:7") == ("on_ramp:3", "roundabout", "u_turn:7")


@pytest.mark.parametrize("bad", ["moon:1", "roundabout:", "roundabout:x", "roundabout:-1"])
def test_a_bad_generated_name_is_a_clear_error(bad):
    with pytest.raises(KeyError, match="family:seed"):
        scenarios.names(bad)


def test_a_generated_suite_is_summarized_and_reported_per_family(tmp_path: Path):
    from giveway.sim.results import Result

    def result(scenario: str, success: bool) -> Result:
        return Result(
            "giveway",
            scenario,
            1000,
            success,
            False,
            0,
            0,
            None,
            None,
            None,
            0,
            False,
            0,
            12.0,
            0,
            100,
            30.0,
            500.0,
        )

    results = [result(f"{f}:{s}", f == "roundabout" or s == 1) for f in ("roundabout", "u_turn") for s in (1, 2)]
    out = summarize(results)
    assert out["per_family"]["roundabout"]["episodes"] == 2
    assert out["per_family"]["roundabout"]["success_ratio"] == 1.0
    assert out["per_family"]["u_turn"]["success_ratio"] == 0.5
    assert "per_family" not in summarize([result("roundabout", True)])
    md = report({"policies": {"giveway": out}}, tmp_path).read_text()
    assert "## roundabout\n" in md and "## u_turn\n" in md and "roundabout:1" not in md
