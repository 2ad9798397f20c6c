"""`giveway tune`'s pure parts: the search space, train only, the two objectives, the choice,
and the YAML it writes that `giveway eval --pipeline-params` and the services load."""

import argparse
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from giveway.runtime.params import load_params
from giveway.services.yield_decider.params import DeciderParams
from giveway.sim import tune
from giveway.sim.eval import pipeline_file


def test_the_shipped_space_holds_every_default_and_names_real_parameters():
    ranges = tune.load_space(tune.SPACE)
    assert ranges
    for r in ranges:
        assert r.low <= tune._default(r) <= r.high  # raises for a name the service lacks


def test_a_bad_space_is_a_clear_error(tmp_path: Path):
    bad = tmp_path / "s.yaml"
    bad.write_text("parameters: {planner: {x: {low: 0, high: 1}}}")
    with pytest.raises(ValueError, match="unknown service 'planner'"):
        tune.load_space(bad)
    bad.write_text("parameters: {decider: {time_threshold: {low: 2, high: 1}}}")
    with pytest.raises(ValueError, match="must be below high"):
        tune.load_space(bad)


def test_tuning_refuses_test_scenarios():
    assert tune.training_names("generated-train", 2)
    for suite in ("generated-test", "roundabout:10000"):
        with pytest.raises(ValueError, match="tune on generated-train"):
            tune.training_names(suite, None)
    assert tune.training_names("roundabout:9999", None) == ("roundabout:9999",)


def _episode(scenario: str, t: float | None) -> dict:
    return {"scenario": scenario, "episode_seed": 1000, "time_through_s": t}


def test_the_time_objective_is_the_worst_familys_ratio_to_sumo_on_the_same_episodes():
    giveway = {
        "success_ratio": 0.9,
        "per_episode": [
            _episode("roundabout:1", 30.0),
            _episode("roundabout:2", 50.0),
            _episode("u_turn:1", 22.0),
            _episode("u_turn:2", None),
        ],
    }
    sumo = {
        "per_episode": [
            _episode("roundabout:1", 40.0),
            _episode("roundabout:2", 40.0),
            _episode("u_turn:1", 20.0),
            _episode("u_turn:2", 99.0),
        ]
    }
    success, ratio = tune.score(giveway, sumo)
    assert success == 0.9 and ratio == pytest.approx(1.1)  # u_turn 22/20; roundabout 40/40


def test_the_choice_is_the_most_successful_then_the_quickest():
    trials = [SimpleNamespace(number=n, values=v) for n, v in enumerate([(0.9, 1.0), (0.95, 1.3), (0.95, 1.2)])]
    assert tune.pick(trials).number == 2
    assert tune.pick([]) is None


def test_the_written_yaml_is_what_eval_and_the_services_load(tmp_path: Path):
    ranges = tune.load_space(tune.SPACE)
    best = SimpleNamespace(
        number=3, values=(0.97, 1.05), params={f"{r.service}.{r.name}": (r.low + r.high) / 2 for r in ranges}
    )
    args = argparse.Namespace(suite="generated-train", per_family=2, episodes=1, seed=1, noise="none")
    tune.write(tmp_path, best, ranges, args)
    items = pipeline_file(str(tmp_path / "tuned.yaml"))
    assert len(items) == len(ranges) and all(i.split(":")[0] in ("decider", "fsm") for i in items)
    decider = load_params(DeciderParams, tmp_path / "decider.yaml")
    r = next(r for r in ranges if r.service == "decider")
    assert getattr(decider, r.name) == pytest.approx((r.low + r.high) / 2, abs=1e-4)
    assert "trial 3" in (tmp_path / "tuned.yaml").read_text()


def test_pipeline_params_must_have_a_section_per_service(tmp_path: Path):
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump({"decider": {"time_threshold": 2.5, "vehicle": {"max_speed": 10}}}))
    assert pipeline_file(str(f)) == ["decider:time_threshold=2.5", "decider:vehicle.max_speed=10"]
    f.write_text("time_threshold: 2.5\n")
    with pytest.raises(ValueError, match="a section per service"):
        pipeline_file(str(f))
