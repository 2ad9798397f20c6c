"""`giveway eval --ray local --jobs 2`: the episodes on two actors of a Ray instance started
for the run, each with its own pipeline, give the serial run's JSON and its decisions in
its order (the serial run is test_sim_eval_jobs's); a failing actor fails the run and leaves
no pipeline behind."""

import uuid
from pathlib import Path

import pytest
from conftest import wait_until
from test_sim_eval_jobs import EPISODES, _eval, _finish, _left, assert_serial_order, run_generated, serial_run

pytestmark = pytest.mark.slow
pytest.importorskip("ray", reason="the ray extra is part of dev")


def test_ray_actors_give_the_serial_runs_json_and_decisions(tmp_path: Path) -> None:
    serial, serial_decisions = serial_run()
    out, decisions = run_generated(tmp_path, "ray", "--ray", "local", "--jobs", "2")
    assert out == serial
    assert_serial_order(serial_decisions)
    assert_serial_order(decisions)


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
