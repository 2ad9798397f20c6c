"""The real pipeline (router, map, prediction, decider, FSM as processes) in the closed loop."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from giveway.schemas.v1 import YieldDecision

REPO = Path(__file__).resolve().parents[2]
SERVICE_CLIS = ("map", "prediction", "yield_decider", "fsm")
missing = [s for s in SERVICE_CLIS if importlib.util.find_spec(f"giveway.services.{s}.cli") is None]
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(bool(missing), reason=f"service CLIs not built yet: {missing}"),
]


def run(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "giveway.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


def test_demo_runs_the_pipeline_and_ends_with_a_verdict_and_a_png(tmp_path: Path):
    record = tmp_path / "decisions.jsonl"
    done = run(
        "demo", "--logs", str(tmp_path / "logs"), "--record", str(record), cwd=tmp_path, timeout=180
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "VERDICT" in done.stdout
    assert "FSM - -> " in done.stdout  # the first behaviour state arrived from the FSM process
    assert (tmp_path / "giveway-demo.png").stat().st_size > 10_000
    assert "stale_steps=0" in done.stdout, done.stdout[-2000:]
    # every decision of the episode, readable without our code: JSON with the SUMO names
    lines = [json.loads(line) for line in record.read_text().splitlines()]
    assert len(lines) > 100
    decisions = [YieldDecision.model_validate(line["message"]) for line in lines]
    assert {d.decision.kind for d in decisions} >= {"yield", "committed"}
    yields = [(line, d) for line, d in zip(lines, decisions, strict=True) if d.decision.kind == "yield"]
    line, d = yields[0]
    # each track it yields to is named by its SUMO vehicle
    assert all(line["vehicles"].get(str(t)) for t in d.decision.yield_to), line["vehicles"]
    times = [line["t"] for line in lines]
    assert times == sorted(times)


def test_giveway_lockstep_episodes_are_reproducible(tmp_path: Path):
    outs = []
    for k in range(2):
        out = tmp_path / f"{k}.json"
        done = run(
            "eval",
            "--suite",
            "left_turn",
            "--episodes",
            "1",
            "--seed",
            "1",
            "--policy",
            "giveway",
            "--json",
            str(out),
            "--workdir",
            str(tmp_path / f"w{k}"),
            "--decisions",
            str(tmp_path / f"{k}.jsonl"),
            cwd=REPO,
        )
        assert done.returncode == 0, done.stderr[-3000:]
        outs.append(json.loads(out.read_text()))
    first, second = (o["policies"]["giveway"]["per_episode"][0] for o in outs)
    assert outs[0] == outs[1], {k: (first[k], second[k]) for k in first if first[k] != second[k]}
    episode = first
    assert episode["stale_steps"] == 0 and episode["steps"] > 100, episode
    # every decision of the run, tagged with its episode and readable without our code
    # (the decider's start-up fail-safes may reach the log before the episode starts)
    lines = [json.loads(line) for line in (tmp_path / "0.jsonl").read_text().splitlines()]
    log = [line for line in lines if line["episode"] is not None]
    assert all(line["t"] is None and line["scenario"] is None for line in lines if line["episode"] is None)
    assert len([line for line in log if line["t"] >= 0]) > 100
    assert {(line["scenario"], line["episode"]) for line in log} == {("left_turn", 1000)}
    named = [line for line in log if line["vehicles"]]
    assert named and all(isinstance(v, str) for line in named for v in line["vehicles"].values())
    assert "committed" in {YieldDecision.model_validate(line["message"]).decision.kind for line in log}


def test_the_bridge_runs_again_against_services_that_outlived_its_last_run(tmp_path: Path):
    from giveway.sim import scenarios
    from giveway.sim.stack import Stack

    scenario = scenarios.build("crossroads", tmp_path / "net", 1000)
    with Stack(tmp_path / "logs") as stack:
        stack.start(scenario.net)
        verdicts = []
        for k in range(2):
            out = tmp_path / f"{k}.json"
            done = run(
                "bridge", "--scenario", "crossroads", "--connect", stack.endpoint, "--quiet",
                "--json", str(out), "--set", "bridge.max_episode_s=6", "--set", "bridge.startup_timeout=20",
                cwd=tmp_path, timeout=120,
            )
            # the second run's pipeline time starts after the first's: a run starting at 0
            # again was rejected as out of order and never answered ("no usable answer")
            assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
            verdicts.append(json.loads(out.read_text())["verdict"])
    assert [v["stale_steps"] for v in verdicts] == [0, 0], verdicts
    assert verdicts[0]["steps"] == verdicts[1]["steps"] > 50, verdicts
