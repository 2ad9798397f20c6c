"""Every stream round-trips; every kind of bad payload is rejected with a specific error."""

import math

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from giveway.schemas import SchemaError, decode, decode_envelope, encode
from giveway.schemas.registry import MODELS, STREAMS
from giveway.schemas.samples import samples
from giveway.schemas.v1 import EgoRoute, EgoState, ObjectList, PredictedObjects, YieldDecision
from giveway.schemas.v1.common import MAX_AGENTS

SAMPLES = samples()


def test_every_registered_schema_has_a_sample():
    assert set(SAMPLES) == set(MODELS)


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_round_trip(name):
    message = SAMPLES[name]
    data = encode(message, seq=5, source="test", stamp=3.25)
    env = decode_envelope(data, type(message))
    assert env.message == message
    assert (env.schema, env.major, env.seq, env.source, env.stamp) == (name, MODELS[name][1], 5, "test", 3.25)


def _body(message, **changes):
    body = msgpack.unpackb(encode(message, seq=1, source="t"), raw=False)
    body.update(changes)
    return body


def _reject(body_or_bytes, model):
    data = body_or_bytes if isinstance(body_or_bytes, bytes) else msgpack.packb(body_or_bytes, use_bin_type=True)
    with pytest.raises(SchemaError) as info:
        decode(data, model)
    return info.value


def test_wrong_major_version():
    err = _reject(_body(SAMPLES["EgoState"], version=[2, 0]), EgoState)
    assert err.field == "<envelope>.version" and "major version 2" in err.problem


def test_unknown_schema():
    err = _reject(_body(SAMPLES["EgoState"], schema="Teleport"), EgoState)
    assert err.field == "<envelope>.schema" and "unknown schema 'Teleport'" in err.problem


def test_schema_of_another_stream():
    err = _reject(_body(SAMPLES["ObjectList"]), EgoState)
    assert "expected EgoState, got ObjectList" in err.problem


def test_missing_field():
    body = _body(SAMPLES["EgoState"])
    del body["payload"]["speed"]
    err = _reject(body, EgoState)
    assert err.field == "payload.speed" and "required" in err.problem.lower()


def test_wrong_type():
    body = _body(SAMPLES["EgoState"])
    body["payload"]["speed"] = "fast"
    err = _reject(body, EgoState)
    assert err.field == "payload.speed"


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers(bad):
    body = _body(SAMPLES["ObjectList"])
    body["payload"]["objects"][0]["x"] = bad
    err = _reject(body, ObjectList)
    assert err.field == "payload.objects[0].x" and "finite" in err.problem


def test_non_finite_envelope_stamp():
    err = _reject(_body(SAMPLES["EgoState"], stamp=math.nan), EgoState)
    assert err.field == "<envelope>.stamp"


def test_truncated_bytes():
    data = encode(SAMPLES["PredictedObjects"], seq=1, source="t")
    err = _reject(data[: len(data) // 2], PredictedObjects)
    assert err.field == "<bytes>" and "msgpack" in err.problem


def test_garbage_that_is_not_a_map():
    err = _reject(msgpack.packb([1, 2, 3]), EgoState)
    assert err.field == "<envelope>"


def test_oversize_array():
    body = _body(SAMPLES["ObjectList"])
    body["payload"]["objects"] = body["payload"]["objects"] * (MAX_AGENTS + 1)
    err = _reject(body, ObjectList)
    assert err.field == "payload.objects" and str(MAX_AGENTS) in err.problem


def test_oversize_bytes_rejected_before_parsing():
    with pytest.raises(SchemaError) as info:
        decode(b"\x00" * 100, EgoState, max_bytes=10)
    assert info.value.field == "<bytes>" and "limit of 10" in info.value.problem


def test_unknown_field_of_same_minor_is_rejected():
    body = _body(SAMPLES["EgoState"])
    body["payload"]["warp_speed"] = 9
    err = _reject(body, EgoState)
    assert err.field == "payload.warp_speed"


def test_newer_minor_version_drops_only_its_added_optional_fields():
    body = _body(SAMPLES["YieldDecision"], version=[1, 7])
    body["payload"]["confidence"] = 0.9
    body["payload"]["decision"]["explanation_url"] = "https://example.invalid"
    message = decode(msgpack.packb(body, use_bin_type=True), YieldDecision)
    assert message == SAMPLES["YieldDecision"]


def test_newer_minor_still_checks_known_fields():
    body = _body(SAMPLES["EgoState"], version=[1, 3])
    body["payload"]["speed"] = math.nan
    assert _reject(body, EgoState).field == "payload.speed"


def test_route_arrays_must_align():
    body = _body(SAMPLES["EgoRoute"])
    body["payload"]["lane_ids"] = body["payload"]["lane_ids"][:-1]
    assert "same length" in _reject(body, EgoRoute).problem


def test_mode_probabilities_must_sum_to_one():
    body = _body(SAMPLES["PredictedObjects"])
    body["payload"]["objects"][0]["modes"][0]["probability"] = 0.5
    assert "sum to 0.5" in _reject(body, PredictedObjects).problem


def test_messages_are_frozen():
    with pytest.raises(ValidationError):
        SAMPLES["EgoState"].speed = 3.0  # type: ignore[misc]


def test_every_stream_limits_its_size():
    assert all(s.max_bytes > 0 for s in STREAMS.values())


@given(st.binary(max_size=512))
def test_random_bytes_never_escape_as_other_errors(data):
    try:
        decode(data, ObjectList)
    except SchemaError:
        pass
