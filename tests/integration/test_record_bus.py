"""The recorder on a real bus: every message of a vehicle's streams kept, a bad one kept
aside and counted (never the end of a recording), drops counted; ``giveway record`` as a
process."""

from pathlib import Path

import zenoh
from conftest import wait_until

from giveway.record.reader import read
from giveway.record.recorder import Recorder
from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.schemas import KeySpace, encode
from giveway.schemas.samples import versioned_samples
from giveway.schemas.v1 import EgoState

KEYS = KeySpace("ego")


def _ego(k: int) -> bytes:
    ego = versioned_samples()["EgoState", 1]
    return encode(ego.model_copy(update={"stamp": 1.0 + 0.1 * k}), seq=10 + k, source="sim_bridge", session="t")


def test_bad_messages_are_kept_aside_and_counted_and_recording_goes_on(router: str, tmp_path: Path):
    cfg = RuntimeConfig(connect=[router])
    recorder = Recorder(tmp_path / "bus.mcap", cfg)
    assert recorder.wait_ready(timeout=30.0)
    bus = zenoh.open(zenoh_config(cfg))
    try:
        state, behaviour = KEYS.stream("ego/state"), versioned_samples()["BehaviorState", 1]
        bus.put(state, _ego(0))
        bus.put(state, b"\xc1 no msgpack")
        bus.put(state, encode(behaviour, seq=1, source="fsm"))  # another stream's schema on this key
        bus.put("giveway/ego/not/a/stream/@v1", _ego(9))
        predicted = versioned_samples()["PredictedObjects", 2]
        bus.put(KEYS.stream("prediction/objects", 2), encode(predicted, seq=4, source="prediction"))
        bus.put(state, _ego(1))
        assert recorder.wait_received(6, timeout=30.0)
    finally:
        bus.close()
    summary = recorder.close()
    assert summary.written == {state: 2, KEYS.stream("prediction/objects", 2): 1}
    assert summary.rejected == {state: 2, "giveway/ego/not/a/stream/@v1": 1}
    assert summary.dropped == {}
    assert any("expected EgoState, got BehaviorState" in r for r in summary.reasons), summary.reasons
    back = read(tmp_path / "bus.mcap")
    assert [r.envelope.seq for r in back if r.key == state] == [10, 11]
    assert isinstance(back[0].envelope.message, EgoState)


def test_a_full_queue_drops_and_counts_instead_of_blocking_the_bus(router: str, tmp_path: Path):
    cfg = RuntimeConfig(connect=[router])
    recorder = Recorder(tmp_path / "full.mcap", cfg, max_queue_bytes=0)
    assert recorder.wait_ready(timeout=30.0)
    bus = zenoh.open(zenoh_config(cfg))
    try:
        for k in range(3):
            bus.put(KEYS.stream("ego/state"), _ego(k))
        assert recorder.wait_received(3, timeout=30.0)
    finally:
        bus.close()
    summary = recorder.close()
    assert summary.dropped == {KEYS.stream("ego/state"): 3} and summary.written == {}
    assert "DROPPED giveway/ego/ego/state/@v1: 3 (queue full)" in "\n".join(summary.lines())


def test_giveway_record_writes_what_came_and_stops_after_count(processes, router: str, tmp_path: Path):
    out = tmp_path / "cli.mcap"
    proc = processes.giveway("record", "--connect", router, "--out", str(out), "--count", "6", name="record")
    started = wait_until(lambda: "recording giveway/ego/**" in processes.log_of(proc), timeout=60.0)
    assert started, processes.log_of(proc)
    assert "no probe" not in processes.log_of(proc)
    bus = zenoh.open(zenoh_config(RuntimeConfig(connect=[router])))
    try:
        for k in range(6):
            bus.put(KEYS.stream("ego/state"), _ego(k))
        assert proc.wait(timeout=60) == 0, processes.log_of(proc)
    finally:
        bus.close()
    log = processes.log_of(proc)
    assert "recorded 6 messages on 1 channels" in log and "dropped 0, rejected 0" in log, log
    assert [r.envelope.seq for r in read(out)] == [10, 11, 12, 13, 14, 15]
