"""`giveway up` over real processes: three computers as namespaces, supervision, clean stop."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import wait_until

from giveway.launcher import netns
from giveway.launcher.placement import DEPLOY

pytestmark = [
    pytest.mark.root,
    pytest.mark.slow,
    pytest.mark.skipif(netns.available() is not None, reason=f"{netns.available()}"),
]
THREE = str(DEPLOY / "placement" / "three-computers.yaml")
STAGES = ("map", "prediction", "yield_decider", "fsm")


def _state(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def _namespaces() -> str:
    return subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout


def test_up_restarts_a_killed_service_and_stops_cleanly(processes, tmp_path: Path) -> None:
    state = tmp_path / "state.json"
    up = processes.giveway(
        "up",
        "--placement",
        THREE,
        "--netns",
        "--state",
        str(state),
        "--logdir",
        str(tmp_path / "logs"),
        name="up",
    )
    ready = wait_until(
        lambda: all(_state(state).get("alive", {}).get(s) for s in STAGES), timeout=25
    )
    assert ready, (
        f"not every stage came alive: {_state(state).get('alive')}\n{processes.log_of(up)[-3000:]}"
    )
    namespaces = list(_state(state)["namespaces"].values())
    assert all(ns in _namespaces() for ns in namespaces)

    victim = _state(state)["pids"]["decider"]
    killed_at = time.monotonic()
    os.kill(victim, signal.SIGKILL)
    assert wait_until(lambda: _state(state)["alive"].get("yield_decider") is False, timeout=5), (
        "the killed decider's liveliness token did not go away"
    )
    assert wait_until(lambda: _state(state)["alive"].get("yield_decider") is True, timeout=30), (
        f"the decider did not come back {time.monotonic() - killed_at:.1f} s after the kill"
    )
    assert _state(state)["pids"]["decider"] != victim
    assert _state(state)["restarts"]["decider"] == 1
    # Restarted after the supervisor's first delay; how long the new process then takes to
    # come alive is the machine's speed (a figure, not a test: 0.5 s idle, 7 s at load 20).
    assert "crashed process=decider" in processes.log_of(up) and "restart_in=0.1" in processes.log_of(up)

    up.send_signal(signal.SIGINT)
    assert up.wait(timeout=20) == 0
    assert not any(ns in _namespaces() for ns in namespaces), "namespaces left behind"
    log = processes.log_of(up)
    for name in (
        "map",
        "prediction",
        "decider",
        "fsm",
        "router-sensing",
        "router-planning",
        "router-control",
    ):
        assert f"stopped process={name}" in log
