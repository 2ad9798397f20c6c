"""The Ray backend's pure parts: a scenario an actor finds no files of is built from its
name into the actor's folder (another node of the cluster), and Ray missing is said."""

import json
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from giveway.schemas.samples import versioned_samples
from giveway.sim import scenarios
from giveway.sim.eval import DecisionLog
from giveway.sim.ray_workers import _ray, on_this_node


def test_a_scenario_whose_files_are_here_is_taken_as_it_is(tmp_path: Path) -> None:
    sc = scenarios.build("left_turn", tmp_path / "driver", 1000)
    assert on_this_node(sc, tmp_path / "node") is sc
    assert not (tmp_path / "node").exists()


@pytest.mark.parametrize("name", ["left_turn", "u_turn:4"])
def test_a_scenario_whose_files_are_elsewhere_is_built_the_same_from_its_name(tmp_path: Path, name: str) -> None:
    sc = scenarios.build(name, tmp_path / "driver", 1001)
    elsewhere = replace(sc, net=Path("/nonexistent") / sc.net.name, routes=Path("/nonexistent") / sc.routes.name)
    built = on_this_node(elsewhere, tmp_path / "node")
    assert built.net.is_file() and built.net.is_relative_to(tmp_path / "node")
    assert built.routes.read_bytes() == sc.routes.read_bytes()
    assert (built.name, built.episode_seed, built.sumo_seed, built.ego_depart) == (
        sc.name, sc.episode_seed, sc.sumo_seed, sc.ego_depart
    )


def test_files_of_no_suite_that_are_not_on_the_node_are_an_error_naming_them(tmp_path: Path) -> None:
    sc = scenarios.Scenario("my_junction", tmp_path / "my.net.xml", tmp_path / "my.rou.xml", "ego", 1, 2, 3.0)
    with pytest.raises(FileNotFoundError, match="my.net.xml.*path every node sees"):
        on_this_node(sc, tmp_path / "node")


def test_without_ray_installed_the_error_says_which_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(RuntimeError, match=r"giveway\[ray\]"):
        _ray()


def test_decision_lines_are_handed_over_once_each() -> None:
    decision = versioned_samples()["YieldDecision", 1]
    lines = DecisionLog()  # no file: kept for take, as a Ray actor sends them back
    lines(decision)
    lines(decision)
    taken = lines.take()
    assert len(taken) == 2 and json.loads(taken[0])["message"]["source_seq"] == decision.source_seq
    assert json.loads(taken[0])["scenario"] is None  # before any episode: the start-up's
    assert lines.take() == []
