"""Placement files: validated by the pydantic model, one source for processes and compose."""

from pathlib import Path

import pytest
import yaml

from giveway.launcher.placement import (
    SERVICES,
    Placement,
    PlacementError,
    load_placement,
    service_argv,
)

PLACEMENTS = Path(__file__).resolve().parents[2] / "deploy" / "placement"


@pytest.mark.parametrize("name", ["single.yaml", "three-computers.yaml"])
def test_shipped_placements_place_every_service_once(name: str) -> None:
    placement = load_placement(PLACEMENTS / name)
    placed = [s for c in placement.computers.values() for s in c.services]
    assert sorted(placed) == sorted(SERVICES)


def test_three_computers_form_a_router_mesh_of_distinct_addresses() -> None:
    placement = load_placement(PLACEMENTS / "three-computers.yaml")
    assert len(placement.computers) == 3
    assert len({c.address for c in placement.computers.values()}) == 3
    for name in placement.computers:
        assert sorted(placement.peers_of(name)) == sorted(set(placement.computers) - {name})
    assert placement.router_endpoint("planning") == "tcp/10.77.0.12:7447"


def _base() -> dict:
    return yaml.safe_load((PLACEMENTS / "three-computers.yaml").read_text())


@pytest.mark.parametrize(
    ("mutate", "problem"),
    [
        (lambda d: d["computers"]["planning"]["services"].append("fsm"), "placed on both"),
        (lambda d: d["computers"]["planning"]["services"].clear(), "placed nowhere: decider"),
        (lambda d: d["computers"]["planning"].update(address="10.77.0.11"), "share address"),
        (lambda d: d["computers"]["planning"].update(address="10.78.0.5"), "not a host address"),
        (lambda d: d.update(subnet="8.8.8.0/24"), "not a private network"),
        (
            lambda d: d["computers"].update({"Bad_Name": d["computers"].pop("planning")}),
            "computer name",
        ),
        (lambda d: d["computers"]["planning"]["services"].append("radar"), "services"),
        (lambda d: d.update(colour="red"), "colour"),
    ],
)
def test_inconsistent_placements_are_refused_with_the_reason(
    tmp_path: Path, mutate, problem: str
) -> None:
    data = _base()
    mutate(data)
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(PlacementError, match=problem):
        load_placement(path)


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(PlacementError, match="does not exist"):
        load_placement(tmp_path / "nope.yaml")


def test_service_argv_fills_placeholders_and_names_a_missing_one() -> None:
    assert service_argv("map", {"map_file": "/m.net.xml"}) == ["map", "serve", "/m.net.xml"]
    with pytest.raises(PlacementError, match="map_file"):
        service_argv("map", {})


def test_placement_model_is_strict() -> None:
    with pytest.raises(ValueError):
        Placement.model_validate({"computers": {"a": {"address": "10.77.0.300", "services": []}}})
