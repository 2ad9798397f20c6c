"""Opt-in: deploy/smoke.sh builds the images and runs deploy/compose.yaml on a Docker engine.

    GIVEWAY_DOCKER_TEST=1 pytest -m docker

As root the script installs what is missing (docker.io, docker-compose, debootstrap),
starts dockerd when none runs and stops it afterwards. It takes minutes (deploy/README.md
has the figures), so the normal suite skips it.
"""

import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"

pytestmark = [
    pytest.mark.docker,
    pytest.mark.slow,
    pytest.mark.skipif(
        os.environ.get("GIVEWAY_DOCKER_TEST") != "1",
        reason="opt-in: GIVEWAY_DOCKER_TEST=1 builds the images and runs deploy/smoke.sh",
    ),
]


def test_smoke_runs_the_stack_and_survives_a_decider_crash(tmp_path: Path) -> None:
    out = tmp_path / "smoke.json"
    done = subprocess.run(
        ["bash", str(DEPLOY / "smoke.sh"), "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert out.is_file(), f"smoke.sh wrote no report (exit {done.returncode}):\n{done.stderr[-4000:]}"
    report = json.loads(out.read_text())
    assert report["success"], f"{report['problems']}\n{done.stderr[-4000:]}"
    assert done.returncode == 0

    compose = yaml.safe_load((DEPLOY / "compose.yaml").read_text())
    checked = {name for name, svc in compose["services"].items() if "healthcheck" in svc}
    assert set(report["healthy"]) == checked
    assert report["verdict"]["success"] is True

    fault = report["fault"]
    assert fault["fail_safe_after_s"] is not None
    assert fault["fail_safe_after_s"] <= fault["fail_safe_limit_s"]
    assert fault["fsm_reason"].startswith("fail-safe: stale decision")
    assert fault["healthy_after_s"] is not None
    assert fault["next_episode_success"] is True

    assert report["left_behind"] == []
    assert report["images"]["runtime_smaller_than_sim"] >= 0.40
