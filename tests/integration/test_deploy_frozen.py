"""`giveway up`: a service frozen with SIGSTOP still exists, but its Diagnostics stop; the
supervisor takes it as unresponsive and restarts it with the backoff of a crash."""

import json
import os
import signal
from pathlib import Path

import pytest
from conftest import wait_until

from giveway.launcher import instance
from giveway.launcher.placement import DEPLOY

pytestmark = pytest.mark.slow
SINGLE = str(DEPLOY / "placement" / "single.yaml")
STAGES = ("map", "prediction", "yield_decider", "fsm")
SILENT_AFTER = 2.0  # [s] --unresponsive-after


def _state(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def test_a_frozen_service_is_restarted(processes, tmp_path: Path) -> None:
    state = tmp_path / "state.json"
    up = processes.giveway(
        "up", "--placement", SINGLE, "--name", "frozen", "--unresponsive-after", str(SILENT_AFTER),
        "--state", str(state), "--logdir", str(tmp_path / "logs"), name="up",
    )
    assert wait_until(lambda: all(_state(state).get("alive", {}).get(s) for s in STAGES), timeout=40), (
        f"not every stage came alive: {_state(state).get('alive')}\n{processes.log_of(up)[-3000:]}"
    )
    # its Diagnostics heard: from now on their silence is noticed
    assert wait_until(lambda: _state(state).get("responsive", {}).get("yield_decider") is True, timeout=20)
    victim = _state(state)["pids"]["decider"]
    os.kill(victim, signal.SIGSTOP)
    try:
        assert wait_until(lambda: _state(state)["restarts"].get("decider") == 1, timeout=30), (
            processes.log_of(up)[-3000:]
        )
    finally:
        if instance.start_time(victim) is not None:
            os.kill(victim, signal.SIGKILL)
    assert _state(state)["pids"]["decider"] != victim
    assert instance.start_time(victim) is None, "the frozen process was not ended"
    log = processes.log_of(up)
    assert "unresponsive process=decider" in log and "no Diagnostics for" in log
    # no other service was taken for frozen meanwhile, and the new decider comes alive
    assert wait_until(lambda: _state(state)["alive"].get("yield_decider") is True, timeout=20)
    assert {n: r for n, r in _state(state)["restarts"].items() if r} == {"decider": 1}
    up.send_signal(signal.SIGINT)
    assert up.wait(timeout=30) == 0
