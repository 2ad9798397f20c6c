"""Acceptance: one closed-loop episode across three namespaced computers, and the same on one.

Episodes run in lockstep, so where the stages run must not change what the referee
judges: success and every safety measure are equal. Start-up is not lockstep (see
below), so timing and the count of unnecessary stops may differ by one.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from giveway.launcher import netns
from giveway.launcher.placement import DEPLOY, SERVICES

pytestmark = pytest.mark.slow
REPO = DEPLOY.parent


def _up(tmp: Path, placement: str, *extra: str) -> dict:
    out = tmp / "verdict.json"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "giveway.cli",
            "up",
            "--placement",
            str(DEPLOY / "placement" / placement),
            "--episodes",
            "1",
            "--json",
            str(out),
            "--logdir",
            str(tmp / "logs"),
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    assert out.is_file(), done.stderr[-3000:]
    report = json.loads(out.read_text())
    assert done.returncode == (0 if report["success"] else 1)
    return report


@pytest.fixture(scope="module")
def three(tmp_path_factory: pytest.TempPathFactory) -> dict:
    if netns.available() is not None:
        pytest.skip(str(netns.available()))
    return _up(tmp_path_factory.mktemp("three"), "three-computers.yaml", "--netns")


@pytest.mark.root
def test_three_computers_in_namespaces_run_a_successful_episode(three: dict) -> None:
    assert three["success"] is True, three["verdict"]
    assert three["netns"] is True
    assert three["computers"] == {
        "sensing": ["map", "prediction"],
        "planning": ["decider"],
        "control": ["fsm", "bridge"],
    }
    assert sorted(s for c in three["computers"].values() for s in c) == sorted(SERVICES)
    assert three["verdict"]["policy"] == "giveway" and three["verdict"]["collision"] is False


@pytest.mark.root
def test_one_computer_gives_the_same_verdict(three: dict, tmp_path: Path) -> None:
    single = _up(tmp_path, "single.yaml")
    assert single["netns"] is False
    assert single["computers"] == {"main": ["map", "prediction", "decider", "fsm", "bridge"]}
    judged = ("success", "collision", "collision_events", "conflicts", "disturbances", "deadlock")
    same = ("scenario", "episode_seed", "policy")
    assert {k: single["verdict"][k] for k in judged + same} == {
        k: three["verdict"][k] for k in judged + same
    }
    # Start-up is not lockstep: whether the bridge's first samples find their subscribers
    # decides if the FSM begins in a fail-safe hold, worth a step or one counted stop.
    assert abs(single["verdict"]["unnecessary_stops"] - three["verdict"]["unnecessary_stops"]) <= 1
    assert abs(single["verdict"]["time_through_s"] - three["verdict"]["time_through_s"]) <= 1.0


@pytest.mark.root
@pytest.mark.skipif(netns.available() is not None, reason=str(netns.available()))
def test_three_computers_with_mutual_tls_and_access_control(tmp_path: Path) -> None:
    secure = _up(tmp_path, "three-computers.yaml", "--netns", "--secure")
    assert secure["secure"] is True
    assert secure["success"] is True, secure["verdict"]
    configs = sorted(p.name for p in (tmp_path / "logs" / "zenoh").iterdir())
    assert "router-planning.json5" in configs and "client-yield_decider.json5" in configs
    router = json.loads((tmp_path / "logs" / "zenoh" / "router-planning.json5").read_text())
    assert router["transport"]["link"]["tls"]["enable_mtls"] is True
    assert router["access_control"]["default_permission"] == "deny"
