"""`giveway up --netns` killed with SIGKILL leaves nothing behind; `giveway down` removes what
a crashed launch left (giveway.launcher.instance)."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO, wait_until

from giveway.launcher import instance, netns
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


def _up(processes, tmp_path: Path, name: str) -> tuple[subprocess.Popen, dict]:
    state = tmp_path / "state.json"
    up = processes.giveway(
        "up", "--placement", THREE, "--netns", "--name", name, "--state", str(state),
        "--logdir", str(tmp_path / "logs"), name="up",
    )
    ready = wait_until(lambda: all(_state(state).get("alive", {}).get(s) for s in STAGES), timeout=40)
    assert ready, f"not every stage came alive: {_state(state).get('alive')}\n{processes.log_of(up)[-3000:]}"
    return up, _state(state)


def _left(tag: str, pids: list[int]) -> dict:
    return {
        "processes": [p for p in pids if instance.start_time(p) is not None],
        "marked": [p.pid for p in instance.marked(tag)],
        "namespaces": instance.namespaces(tag),
    }


def _nothing(left: dict) -> bool:
    return not any(left.values())


def test_sigkill_of_up_leaves_no_process_and_no_namespace(processes, tmp_path: Path) -> None:
    up, state = _up(processes, tmp_path, "kill9")
    tag = state["tag"]
    pids = [*state["pids"].values(), state["watchdog"]]
    assert len(state["namespaces"]) == 3 and set(instance.namespaces(tag)) >= set(state["namespaces"].values())
    up.send_signal(signal.SIGKILL)
    up.wait()
    assert wait_until(lambda: _nothing(_left(tag, pids)), timeout=10), (
        f"left after 10 s: {_left(tag, pids)}\n{(tmp_path / 'logs' / 'watchdog.log').read_text()[-2000:]}"
    )
    assert instance.read_record(tag) is None


def test_down_removes_what_a_crashed_launch_left(processes, tmp_path: Path) -> None:
    up, state = _up(processes, tmp_path, "crashed")
    tag = state["tag"]
    # the launcher and its watchdog both gone at once: nothing cleans up after them
    os.kill(state["watchdog"], signal.SIGKILL)
    up.send_signal(signal.SIGKILL)
    up.wait()
    assert instance.namespaces(tag), "the namespaces should outlive a launch that could not clean up"
    done = subprocess.run(
        [sys.executable, "-m", "giveway.cli", "down", "--placement", THREE, "--name", "crashed"],
        capture_output=True, text=True, timeout=60, cwd=REPO,
    )
    assert done.returncode == 0, done.stderr
    left = _left(tag, list(state["pids"].values()))
    assert _nothing(left), (left, done.stderr)
    assert instance.read_record(tag) is None
    # and a new launch of the placement starts where the crashed one was
    up, state = _up(processes, tmp_path / "again", "crashed")
    assert state["tag"] == tag
    up.send_signal(signal.SIGINT)
    assert up.wait(timeout=30) == 0
    assert not instance.namespaces(tag)
