"""Every stream round-trips; every kind of bad payload is rejected with a specific error."""

import math

import msgpack
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from giveway.schemas import SchemaError, decode, decode_envelope, encode, v2
from giveway.schemas.registry import STREAMS, VERSIONS
from giveway.schemas.samples import versioned_samples
from giveway.schemas.v1 import EgoRoute, EgoState, ObjectList, PredictedObjects, YieldDecision
from giveway.schemas.v1.common import MAX_AGENTS

EVERY = versioned_samples()
SAMPLES = {name: message for (name, major), message in EVERY.items() if major == 1}


def test_every_registered_schema_has_a_sample():
    assert set(EVERY) == set(VERSIONS)


@pytest.mark.parametrize(("name", "major"), sorted(EVERY))
def test_round_trip(name, major):
    message = EVERY[name, major]
    data = encode(message, seq=5, source="test", stamp=3.25)
    env = decode_envelope(data, type(message))
    assert env.message == message
    assert (env.schema, env.major, env.seq, env.source, env.stamp) == (name, major, 5, "test", 3.25)


def _body(message, **changes):
    body = msgpack.unpackb(encode(message, seq=1, source="t"), raw=False)
    body.update(changes)
    return body


def _reject(body_or_bytes, model):
    data = body_or_bytes if isinstance(body_or_bytes, bytes) else msgpack.packb(body_or_bytes, use_bin_type=True)
    with pytest.raises(SchemaError) as info:
        decode_envelope(data, model)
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


# -- PredictedObjects v2: packed trajectories ------------------------------------------------

V2 = EVERY["PredictedObjects", 2]


def _v2_body(points: bytes | list, *, mode=0):
    body = _body(V2)
    body["payload"]["objects"][0]["modes"][mode]["trajectory"] = points
    return body


def _packed(rows) -> bytes:
    return np.asarray(rows, dtype="<f8").tobytes()


def test_v2_trajectory_decodes_to_a_read_only_array_over_the_received_bytes():
    message = decode(encode(V2, seq=1, source="t"), v2.PredictedObjects)
    points = message.objects[0].modes[0].trajectory
    assert isinstance(points, np.ndarray) and points.shape == (3, 5) and points.dtype == np.float64
    assert not points.flags.writeable
    assert points[1].tolist() == [0.5, 40.0, 0.65, 1.5708, 8.3]


def test_v2_packs_each_trajectory_as_one_bin_of_little_endian_float64():
    body = _body(V2)
    packed = body["payload"]["objects"][0]["modes"][0]["trajectory"]
    assert isinstance(packed, bytes) and len(packed) == 3 * v2.POINT_BYTES
    assert np.frombuffer(packed, dtype="<f8").reshape(3, 5).tolist() == V2.objects[0].modes[0].trajectory.tolist()


def test_v2_mode_copies_an_array_it_is_built_from():
    rows = np.array([[0.0, 1.0, 2.0, 0.0, 3.0], [1.0, 4.0, 2.0, 0.0, 3.0]])
    mode = v2.Mode(kind="forward", probability=1.0, lane_ids=[], trajectory=rows)
    rows[0, 1] = 99.0
    assert mode.trajectory[0, 1] == 1.0 and not mode.trajectory.flags.writeable


def test_v2_trajectory_length_must_be_whole_points():
    err = _reject(_v2_body(_packed([[0.0, 1, 2, 3, 4]]) + b"\x00" * 8), v2.PredictedObjects)
    assert err.field == "payload.objects[0].modes[0].trajectory"
    assert "48 bytes are not a whole number of 40-byte points" in err.problem


@pytest.mark.parametrize(("n", "expected"), [(0, "0 points"), (201, "201 points")])
def test_v2_trajectory_point_count_is_bounded(n, expected):
    rows = [[0.25 * k, 1.0, 2.0, 0.0, 3.0] for k in range(n)]
    err = _reject(_v2_body(_packed(rows) if rows else b""), v2.PredictedObjects)
    assert err.field == "payload.objects[0].modes[0].trajectory"
    assert expected in err.problem and "1 to 200" in err.problem


def test_v2_trajectory_as_a_list_of_tuples_is_refused():
    # the v1 wire form under a v2 envelope
    err = _reject(_v2_body([[0.0, 1.0, 2.0, 0.0, 3.0]]), v2.PredictedObjects)
    assert err.field == "payload.objects[0].modes[0].trajectory"
    assert "msgpack bin" in err.problem and "list" in err.problem


@pytest.mark.parametrize(
    ("row", "column", "value", "expected"),
    [
        (1, 2, math.nan, "objects[0].modes[0].trajectory[1]: y = nan is not a finite number"),
        (2, 4, math.inf, "objects[0].modes[0].trajectory[2]: v = inf is not a finite number"),
        (0, 0, -0.5, "objects[0].modes[0].trajectory[0]: t = -0.5 s is negative"),
        (2, 0, 0.25, "objects[0].modes[0].trajectory[2]: t = 0.25 s is before the previous point's 0.5 s"),
    ],
)
def test_v2_point_values_are_checked_with_where_and_what(row, column, value, expected):
    rows = V2.objects[0].modes[0].trajectory.copy()
    rows[row, column] = value
    err = _reject(_v2_body(_packed(rows)), v2.PredictedObjects)
    assert err.field == "payload" and expected in err.problem


def test_v2_names_the_agent_and_mode_of_a_bad_point():
    good = V2.objects[0]
    half = [m.model_copy(update={"probability": 0.5}) for m in good.modes * 2]
    bad = half[1].trajectory.copy()
    bad[2, 1] = math.nan
    objects = [good, good.model_copy(update={"modes": half})]
    body = _body(V2.model_copy(update={"objects": objects}))
    body["payload"]["objects"][1]["modes"][1]["trajectory"] = _packed(bad)
    assert "objects[1].modes[1].trajectory[2]: x = nan" in _reject(body, v2.PredictedObjects).problem


def test_v2_points_are_checked_when_built_in_python_too():
    rows = V2.objects[0].modes[0].trajectory.copy()
    rows[0, 0] = -1.0
    mode = V2.objects[0].modes[0].model_copy(update={"trajectory": rows})
    with pytest.raises(ValidationError, match=r"trajectory\[0\]: t = -1.0 s is negative"):
        v2.PredictedObjects(stamp=1.0, source_stamp=1.0, source_seq=1,
                            objects=[V2.objects[0].model_copy(update={"modes": [mode]})])


def test_v2_mode_probabilities_must_sum_to_one():
    body = _body(V2)
    body["payload"]["objects"][0]["modes"][0]["probability"] = 0.5
    assert "sum to 0.5" in _reject(body, v2.PredictedObjects).problem


def test_v2_agent_count_is_bounded():
    body = _body(V2)
    body["payload"]["objects"] = body["payload"]["objects"] * (MAX_AGENTS + 1)
    err = _reject(body, v2.PredictedObjects)
    assert err.field == "payload.objects" and str(MAX_AGENTS) in err.problem


def test_v2_json_dump_lists_the_points():
    dumped = V2.model_dump(mode="json")
    assert dumped["objects"][0]["modes"][0]["trajectory"][2] == [1.0, 40.0, 4.8, 1.5708, 8.3]


def test_v1_and_v2_payloads_are_each_refused_by_the_other_reader():
    err = _reject(encode(SAMPLES["PredictedObjects"], seq=1, source="t"), v2.PredictedObjects)
    assert err.field == "<envelope>.version" and "major version 1 of PredictedObjects" in err.problem
    err = _reject(encode(V2, seq=1, source="t"), PredictedObjects)
    assert err.field == "<envelope>.version" and "major version 2 of PredictedObjects" in err.problem


def test_unregistered_major_names_the_supported_ones():
    err = _reject(_body(V2, version=[4, 0]), None)
    assert err.field == "<envelope>.version" and "major version 4" in err.problem and "reads 1, 2, 3" in err.problem


def test_object_list_1_1_carries_the_turn_signal_and_1_0_payloads_still_decode():
    car = SAMPLES["ObjectList"].objects[0]
    signalled = ObjectList(stamp=1.0, objects=[car.model_copy(update={"turn_signal": "left"})])
    assert decode(encode(signalled, seq=1, source="test", stamp=1.0), ObjectList) == signalled
    old = _body(SAMPLES["ObjectList"], version=[1, 0])  # a producer from before 1.1
    del old["payload"]["objects"][0]["turn_signal"]
    assert decode(msgpack.packb(old, use_bin_type=True), ObjectList).objects[0].turn_signal is None


def test_an_unknown_turn_signal_is_rejected_by_name():
    body = _body(SAMPLES["ObjectList"])
    body["payload"]["objects"][0]["turn_signal"] = "blinking"
    assert _reject(body, ObjectList).field == "payload.objects[0].turn_signal"


def test_yield_decision_1_1_counts_omitted_agents_and_1_0_payloads_still_decode():
    old = _body(SAMPLES["YieldDecision"], version=[1, 0])  # a producer from before 1.1
    del old["payload"]["decision"]["omitted"]
    assert decode(msgpack.packb(old, use_bin_type=True), YieldDecision).decision.omitted == {}
    counted = SAMPLES["YieldDecision"].model_copy(
        update={"decision": SAMPLES["YieldDecision"].decision.model_copy(update={"omitted": {"route_follower": 4}})}
    )
    assert decode(encode(counted, seq=1, source="test"), YieldDecision).decision.omitted == {"route_follower": 4}


@pytest.mark.parametrize(("omitted", "field"), [
    ({"collision": 2}, "payload.decision.yield.omitted.collision.[key]"),
    ({"route_follower": 0}, "payload.decision.yield.omitted.route_follower"),
])
def test_a_bad_omitted_count_is_rejected_by_name(omitted, field):
    body = _body(SAMPLES["YieldDecision"])
    body["payload"]["decision"]["omitted"] = omitted
    assert _reject(body, YieldDecision).field == field
