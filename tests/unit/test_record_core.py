"""Recordings: keys to streams, channel schemas, the MCAP file written and read back, and
the comparison of recorded with new answers, on plain data (no Zenoh)."""

import json
from pathlib import Path

import jsonschema
import msgpack
import pytest
from conftest import as_json
from mcap.reader import make_reader

from giveway.record.channels import (
    MESSAGE_ENCODING,
    REJECTED_SUFFIX,
    SCHEMA_ENCODING,
    envelope_schema,
    path_of_key,
    schema_name,
    stream_of_key,
)
from giveway.record.compare import Answer, compare, critical_agent, differing_fields, first_per_source, settled_from
from giveway.record.reader import read
from giveway.record.writer import McapSink
from giveway.schemas import KeySpace, encode
from giveway.schemas.registry import STREAM_VERSIONS, stream_version
from giveway.schemas.samples import versioned_samples

KEYS = KeySpace("ego")


def _key(stream) -> str:
    return KEYS.diagnostics("fsm") if stream.path == "diagnostics" else KEYS.stream(stream)


def _every_stream():
    return [s for versions in STREAM_VERSIONS.values() for s in versions.values()]


def test_every_key_names_its_stream_and_major():
    for stream in _every_stream():
        assert stream_of_key(_key(stream)) is stream
    assert stream_of_key("giveway/ego/diagnostics/yield_decider/@v1").path == "diagnostics"
    assert path_of_key("giveway/ego/diagnostics/fsm/@v1") == "diagnostics/fsm"
    assert stream_of_key("giveway/ego/perception/objects/@v7") is None
    assert stream_of_key("giveway/ego/nothing/here/@v1") is None
    assert stream_of_key("other/ego/ego/state/@v1") is None
    assert schema_name(stream_version("prediction/objects", 2)) == "giveway.PredictedObjects.v2"


@pytest.mark.parametrize("stream", _every_stream(), ids=lambda s: f"{s.path}@v{s.major}")
def test_the_sample_envelope_validates_against_its_channel_schema(stream):
    schema = envelope_schema(stream)
    jsonschema.Draft202012Validator.check_schema(schema)
    message = versioned_samples()[stream.schema, stream.major]
    data = encode(message, seq=3, source="test", session="s1")
    jsonschema.validate(as_json(msgpack.unpackb(data)), schema)
    broken = as_json(msgpack.unpackb(data))
    broken["payload"]["stamp"] = "late"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, schema)


def test_a_file_holds_one_channel_per_key_and_reads_back(tmp_path: Path):
    path = tmp_path / "r.mcap"
    sink = McapSink(path)
    written = []
    for k, stream in enumerate(_every_stream()):
        data = encode(versioned_samples()[stream.schema, stream.major], seq=100 + k, source="test")
        sink.write(_key(stream), data, log_time=1000 + k, stamp=12.5, seq=100 + k)
        written.append(_key(stream))
    sink.reject(KEYS.stream("ego/state"), b"\xc1 not msgpack", log_time=5000, reason="bad bytes")
    sink.close({"written": str(len(written))})

    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert set(topics) == set(written) | {KEYS.stream("ego/state") + REJECTED_SUFFIX}
    for key in written:
        channel = topics[key]
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == MESSAGE_ENCODING and schema.encoding == SCHEMA_ENCODING
        assert schema.name == schema_name(stream_of_key(key))
        assert json.loads(schema.data)["title"] == schema.name
    assert topics[KEYS.stream("ego/state") + REJECTED_SUFFIX].schema_id == 0
    assert metadata["giveway.recording"] == {"written": str(len(written))}
    back = read(path)
    assert [r.key for r in back] == written  # the rejected channel has no schema: not read
    assert [r.envelope.seq for r in back] == list(range(100, 100 + len(written)))
    assert [r.key for r in read(path, ["ego/state"])] == [KEYS.stream("ego/state")]


def _decision(stamp: float, kind: str, seq: int = 1, **extra) -> Answer:
    decision = {"kind": kind, "agents": extra.pop("agents", []), **extra}
    return Answer("decision/yield", stamp, seq, {"stamp": stamp, "source_stamp": stamp, "source_seq": seq,
                                                  "decision": decision})


def _state(stamp: float, state: str, speed: float) -> Answer:
    return Answer("behavior/state", stamp, 9, {"state": state, "target_speed": speed, "source_seq": 9})


def test_the_same_answers_compare_without_differences_whatever_their_seq():
    recorded = [_decision(61.0, "clear", seq=5), _state(61.0, "Forward", 13.9)]
    now = [_decision(61.0, "clear", seq=77), _state(61.0, "Forward", 13.9)]
    assert compare(recorded, now) == {"compared": 2, "differences": 0, "items": []}


def test_a_changed_decision_is_told_with_its_time_agent_and_ttc():
    agents = [
        {"track_id": 12, "verdict": "collision", "ttc": 1.8},
        {"track_id": 3, "verdict": "no_conflict", "ttc": 0.4},
    ]
    recorded = [_decision(101.2, "yield", agents=agents, yield_to=[12]), _decision(101.3, "clear")]
    now = [_decision(101.2, "clear", agents=agents), _decision(101.3, "clear")]
    report = compare(recorded, now, t0=60.0)
    assert (report["compared"], report["differences"]) == (2, 1)
    (item,) = report["items"]
    assert item["text"] == (
        "t = 41.2 s: decision/yield recorded yield (agent 12, TTC 1.80 s), now clear (agent 3, TTC 0.40 s)"
    )
    assert (item["agent"], item["ttc"], item["recorded_seq"]) == (12, 1.8, 1)
    assert "decision.kind" in item["fields"]


def test_missing_and_extra_answers_are_differences_and_the_warm_up_is_not_compared():
    recorded = [_decision(1.0, "fail_safe", reason="no map"), _decision(20.0, "clear"), _decision(20.1, "clear")]
    now = [_decision(1.0, "clear"), _decision(20.0, "clear"), _decision(20.05, "clear")]
    report = compare(recorded, now, since=settled_from([1.0, 1.1, 20.0, 20.1], restart_gap=5.0))
    assert report["compared"] == 2
    assert [i["text"] for i in report["items"]] == [
        "t = 20.1 s: decision/yield recorded no answer, now clear",
        "t = 20.1 s: decision/yield recorded clear, now no answer",
    ]


def test_heartbeats_repeat_a_state_and_only_the_first_per_source_counts():
    first = first_per_source([_state(5.0, "YieldStop", 0.0), _state(5.0, "Forward", 3.0), _state(5.1, "Forward", 3.0)])
    assert [a.payload["state"] for a in first.values()] == ["YieldStop", "Forward"]


def test_differing_fields_name_where_and_ignore_the_new_seq():
    a = {"source_seq": 1, "decision": {"agents": [{"ttc": 1.0}, {"ttc": 2.0}]}, "leader": None}
    b = {"source_seq": 2, "decision": {"agents": [{"ttc": 1.0}, {"ttc": 2.5}]}, "leader": {"gap": 3}}
    assert differing_fields(a, b) == ["decision.agents[1].ttc", "leader"]
    assert differing_fields({"x": [1]}, {"x": [1, 2]}) == ["x (length 1 vs 2)"]


def test_the_critical_agent_is_the_yielded_to_one_with_the_smallest_ttc():
    agents = [{"track_id": 1, "ttc": 0.5}, {"track_id": 2, "ttc": 2.0}, {"track_id": 3, "ttc": 1.0}]
    assert critical_agent({"decision": {"agents": agents, "yield_to": [2, 3]}}) == (3, 1.0)
    assert critical_agent({"decision": {"agents": agents}}) == (1, 0.5)
    assert critical_agent({"decision": {"agents": [], "yield_to": [4]}}) == (4, None)
    assert critical_agent({"state": "Forward"}) == (None, None)


def test_settled_from_is_the_first_stamp_after_the_first_restart_jump():
    assert settled_from([0.0, 0.1, 0.2, 10.4, 10.5], 5.0) == 10.4
    assert settled_from([3.0, 3.1], 5.0) == 3.0
