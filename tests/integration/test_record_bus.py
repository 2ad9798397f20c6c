"""The recorder on a real bus: every message of a vehicle's streams kept, a bad one kept
aside and counted (never the end of a recording), drops counted; ``giveway record`` as a
process."""

from pathlib import Path

import pytest
import zenoh
from conftest import wait_until

from giveway.record.reader import read
from giveway.record.recorder import Recorder
from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.schemas import KeySpace, encode
from giveway.schemas.samples import versioned_samples
from giveway.schemas.v1 import EgoState

KEYS = KeySpace("ego")
STATE = KEYS.stream("ego/state")
UNKNOWN = "giveway/ego/not/a/stream/@v1"
PREDICTED = KEYS.stream("prediction/objects", 2)


def _ego(k: int) -> bytes:
    ego = versioned_samples()["EgoState", 1]
    return encode(ego.model_copy(update={"stamp": 1.0 + 0.1 * k}), seq=10 + k, source="sim_bridge", session="t")


class Bus:
    """A session of its own with one publisher per key, each put once Zenoh has told it of a
    matching subscriber (a sample put before that reaches nobody)."""

    def __init__(self, router: str) -> None:
        self.session = zenoh.open(zenoh_config(RuntimeConfig(connect=[router])))
        self.pubs: dict[str, zenoh.Publisher] = {}

    def put(self, key: str, data: bytes) -> None:
        if key not in self.pubs:
            self.pubs[key] = pub = self.session.declare_publisher(key)
            assert wait_until(lambda: pub.matching_status.matching, timeout=30.0), f"nobody subscribes {key}"
        self.pubs[key].put(data)

    def close(self) -> None:
        self.session.close()


@pytest.fixture
def bus(router: str):
    b = Bus(router)
    yield b
    b.close()


@pytest.fixture
def recorders():
    """Recorders a test opens, closed at teardown whatever happened (their sessions too)."""
    opened: list[Recorder] = []
    yield opened
    for r in opened:
        if not r.closed:
            r.close()


def test_bad_messages_are_kept_aside_and_counted_and_recording_goes_on(router, bus, recorders, tmp_path: Path):
    recorder = Recorder(tmp_path / "bus.mcap", RuntimeConfig(connect=[router]))
    recorders.append(recorder)
    assert recorder.wait_ready(timeout=30.0)
    bus.put(STATE, _ego(0))
    bus.put(STATE, b"\xc1 no msgpack")
    bus.put(STATE, encode(versioned_samples()["BehaviorState", 1], seq=1, source="fsm"))  # another stream's schema
    bus.put(UNKNOWN, _ego(9))
    bus.put(PREDICTED, encode(versioned_samples()["PredictedObjects", 2], seq=4, source="prediction"))
    bus.put(STATE, _ego(1))
    received = recorder.wait_received(6, timeout=30.0)
    summary = recorder.close()
    assert received, summary.lines()
    assert summary.written == {STATE: 2, PREDICTED: 1}, summary.lines()
    assert summary.rejected == {STATE: 2, UNKNOWN: 1}, summary.lines()
    assert summary.dropped == {}
    assert any("expected EgoState, got BehaviorState" in r for r in summary.reasons), summary.reasons
    back = [r for r in read(tmp_path / "bus.mcap") if r.key == STATE]  # (keys have no order among them)
    assert [r.envelope.seq for r in back] == [10, 11]
    assert all(isinstance(r.envelope.message, EgoState) for r in back)


def test_a_full_queue_drops_and_counts_instead_of_blocking_the_bus(router, bus, recorders, tmp_path: Path):
    recorder = Recorder(tmp_path / "full.mcap", RuntimeConfig(connect=[router]), max_queue_bytes=0)
    recorders.append(recorder)
    assert recorder.wait_ready(timeout=30.0)
    for k in range(3):
        bus.put(STATE, _ego(k))
    received = recorder.wait_received(3, timeout=30.0)
    summary = recorder.close()
    assert received, summary.lines()
    assert summary.dropped == {STATE: 3} and summary.written == {}
    assert "DROPPED giveway/ego/ego/state/@v1: 3 (queue full)" in "\n".join(summary.lines())


def test_giveway_record_writes_what_came_and_stops_after_count(processes, router, bus, tmp_path: Path):
    out = tmp_path / "cli.mcap"
    proc = processes.giveway("record", "--connect", router, "--out", str(out), "--count", "6", name="record")
    started = wait_until(lambda: "recording giveway/ego/**" in processes.log_of(proc), timeout=60.0)
    assert started, processes.log_of(proc)
    assert "no probe" not in processes.log_of(proc)
    for k in range(6):
        bus.put(STATE, _ego(k))
    assert proc.wait(timeout=60) == 0, processes.log_of(proc)
    log = processes.log_of(proc)
    assert "recorded 6 messages on 1 channels" in log and "dropped 0, rejected 0" in log, log
    assert [r.envelope.seq for r in read(out)] == [10, 11, 12, 13, 14, 15]
