"""Fail-safe under faults, over the real closed loop started by `giveway up`.

- crash: kill -9 one stage while ego yields at the roundabout; the launcher restarts it, its
  liveliness comes back and the episode still ends without collision or conflict (how long
  the restarted stage takes to start is the machine's speed, a figure, not a test: the
  supervisor's first restart delay is 0.1 s, and the map's start-up alone took 1.7-5.8 s at a
  load average of 11 on a 2-core VM);
- link cut: three computers as namespaces; the planning computer (the decider) is cut off
  while ego drives towards the yield line; within the FSM's staleness limit every behaviour
  state is a stopping one, and once the link is back the episode completes successfully.

Episodes run in lockstep, so the outage is the same number of simulated steps on any machine.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import wait_until

from giveway.launcher import netns
from giveway.launcher.placement import DEPLOY

pytestmark = pytest.mark.slow

SINGLE = str(DEPLOY / "placement" / "single.yaml")
THREE = str(DEPLOY / "placement" / "three-computers.yaml")
FSM_DECISION_TIMEOUT = 0.5  # [s] services/fsm/fsm.yaml decision_timeout
STOPPING = {
    "YieldStop",
    "YieldWait",
    "StopLineStop",
    "StopLineWait",
    "TrafficLightStop",
    "TrafficLightWait",
    "EmergencyStop",
}

# Records behavior/state with the local monotonic clock (the same clock in every namespace).
RECORDER = """
import json, sys, threading, time, zenoh
from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.schemas import KeySpace, decode_envelope
cfg = RuntimeConfig.from_sources(mode="client", connect=[sys.argv[1]])
s = zenoh.open(zenoh_config(cfg))
def on(sample):
    m = decode_envelope(sample.payload.to_bytes()).message
    print(json.dumps({"t": time.monotonic(), "state": m.state, "v": m.target_speed,
                      "stop_distance": m.stop_distance, "reason": m.reason}), flush=True)
s.declare_subscriber(KeySpace(cfg.vehicle).stream("behavior/state"), on)
threading.Event().wait()
"""


def _recorded(text: str) -> list[dict]:
    """The recorder's states (a line still being written is left out)."""
    states = []
    for line in text.splitlines():
        if line.startswith("{"):
            try:
                states.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return states


def _state(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def _text(path: Path) -> str:
    return path.read_text() if path.exists() else ""


def _launch(processes, tmp_path: Path, placement: str, *extra: str):
    state, out, logs = tmp_path / "state.json", tmp_path / "verdict.json", tmp_path / "logs"
    up = processes.giveway(
        "up",
        "--placement",
        placement,
        "--episodes",
        "1",
        "--json",
        str(out),
        "--state",
        str(state),
        "--logdir",
        str(logs),
        *extra,
        name="up",
    )
    return up, state, out, logs


def _verdict(up, out: Path, processes) -> dict:
    assert up.wait(timeout=120) in (0, 1), processes.log_of(up)[-3000:]
    assert out.is_file(), processes.log_of(up)[-3000:]
    return json.loads(out.read_text())


@pytest.mark.parametrize("service", ["map", "prediction", "decider", "fsm"])
def test_a_stage_killed_mid_episode_is_restarted_and_ego_stays_safe(
    processes, tmp_path: Path, service
) -> None:
    up, state, out, logs = _launch(processes, tmp_path, SINGLE)
    bridge_log = logs / "bridge-0.log"
    # Kill while ego is braking for priority traffic at the roundabout.
    assert wait_until(lambda: "-> YieldStop" in _text(bridge_log), timeout=60), processes.log_of(
        up
    )[-3000:]
    victim = _state(state)["pids"][service]
    token = {"decider": "yield_decider"}.get(service, service)
    killed_at = time.monotonic()
    os.kill(victim, signal.SIGKILL)
    assert wait_until(lambda: _state(state)["pids"].get(service) not in (None, victim), timeout=5)
    assert wait_until(
        lambda: (
            _state(state)["alive"].get(token) is False
            or _state(state)["restarts"].get(service, 0) >= 1
        ),
        timeout=5,
    )
    assert wait_until(lambda: _state(state)["alive"].get(token) is True, timeout=30), (
        f"{service} not back {time.monotonic() - killed_at:.2f} s after the kill"
    )

    report = _verdict(up, out, processes)
    verdict = report["verdict"]
    assert report["restarts"] == {service: 1}
    assert verdict["collision"] is False and verdict["conflicts"] == 0, verdict
    assert report["success"], verdict


@pytest.mark.root
@pytest.mark.skipif(netns.available() is not None, reason=f"{netns.available()}")
def test_cutting_the_decider_off_stops_ego_and_the_episode_completes(
    processes, tmp_path: Path
) -> None:
    up, state, out, logs = _launch(processes, tmp_path, THREE, "--netns")
    bridge_log = logs / "bridge-0.log"
    # Ego has left the start and drives towards the yield line on live decisions.
    assert wait_until(lambda: "-> Forward" in _text(bridge_log), timeout=60), processes.log_of(up)[
        -3000:
    ]
    st = _state(state)
    recorder = processes.start(
        [
            "ip",
            "netns",
            "exec",
            st["namespaces"]["control"],
            sys.executable,
            "-c",
            RECORDER,
            st["endpoints"]["control"],
        ],
        name="recorder",
    )
    assert wait_until(lambda: processes.log_of(recorder).count("\n") > 3, timeout=10)
    cut = ["ip", "-n", st["switch"], "link", "set", st["ports"]["planning"]]
    subprocess.run([*cut, "down"], check=True)
    cut_at = time.monotonic()

    def stopped_stale() -> bool:
        """The FSM has published a stale stop and 20 states (2 s of heartbeats) since the
        staleness limit plus one FSM tick and delivery: enough to check them."""
        late = [s for s in _recorded(processes.log_of(recorder)) if s["t"] >= cut_at + FSM_DECISION_TIMEOUT + 0.3]
        return len(late) >= 20 and any("stale" in s["reason"] for s in late)

    assert wait_until(stopped_stale, timeout=15), _recorded(processes.log_of(recorder))[-5:]
    subprocess.run([*cut, "up"], check=True)
    restored_at = time.monotonic()

    report = _verdict(up, out, processes)
    states = _recorded(processes.log_of(recorder))
    # Allow the staleness limit plus one FSM tick and delivery.
    window = [s for s in states if cut_at + FSM_DECISION_TIMEOUT + 0.3 <= s["t"] <= restored_at]
    assert window, "the FSM published nothing while the decider was cut off"
    # Stopping at the line: a stopping state with a stop point ahead, target speed only falling.
    moving = [s for s in window if s["state"] not in STOPPING or s["stop_distance"] is None]
    assert not moving, f"FSM kept ego going on old data: {moving[:3]}"
    assert all(b["v"] <= a["v"] + 1e-6 for a, b in zip(window, window[1:], strict=False)), (
        f"target speed rose while the decider was cut off: {[s['v'] for s in window]}"
    )
    assert all(s["stop_distance"] > -0.5 for s in window), "ego passed the stop line on old data"
    assert any("stale" in s["reason"] for s in window), window[:2]
    verdict = report["verdict"]
    assert verdict["collision"] is False and verdict["conflicts"] == 0, verdict
    assert report["success"], verdict
    assert report["computers"]["planning"] == ["decider"]
