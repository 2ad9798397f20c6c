"""`giveway eval --ray local --jobs 2`: the episodes on two actors of a Ray instance started
for the run, each with its own pipeline, give the serial run's JSON and decisions; a
failing actor fails the run and leaves no pipeline behind."""

import json
import uuid
from pathlib import Path

import pytest
from conftest import wait_until
from test_sim_eval_jobs import EPISODES, _eval, _finish, _left

pytestmark = pytest.mark.slow
pytest.importorskip("ray", reason="the ray extra is part of dev")


def test_ray_actors_give_the_serial_runs_json_and_decisions(tmp_path: Path) -> None:
    outs, decisions = {}, {}
    for name, extra in (("serial", ()), ("ray", ("--ray", "local", "--jobs", "2"))):
        out, lines = tmp_path / f"{name}.json", tmp_path / f"{name}.jsonl"
        rc, err = _finish(_eval(
            tmp_path, name, *EPISODES, "--policy", "giveway,never-yield", *extra,
            "--json", str(out), "--decisions", str(lines),
        ))
        assert rc == 0, err[-3000:]
        outs[name] = out.read_bytes()
        decisions[name] = [json.loads(line) for line in lines.read_text().splitlines()]
    assert outs["serial"] == outs["ray"]
    for rows in decisions.values():
        keys = [r["episode"] for r in rows if r["episode"] is not None]
        assert keys == sorted(keys) and set(keys) == {1000, 1001, 1002}, "episodes in the serial order"


def test_a_failing_ray_actor_fails_the_run_and_stops_every_pipeline(tmp_path: Path) -> None:
    tag = f"ray-{uuid.uuid4().hex[:8]}"
    rc, err = _finish(_eval(
        tmp_path, "fail", *EPISODES, "--policy", "giveway", "--ray", "local", "--jobs", "2",
        "--pipeline-set", "decider:no_such_parameter=1", "--json", str(tmp_path / "x.json"), tag=tag,
    ))
    assert rc == 1, err[-3000:]
    assert "policy giveway: ray job" in err and "decider" in err, err[-3000:]
    assert not (tmp_path / "x.json").exists()
    assert wait_until(lambda: not [c for c in _left(tag) if "serve" in c or "router" in c], timeout=60), _left(tag)
