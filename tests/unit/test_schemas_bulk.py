"""Readers decode PredictedObjects v2 with the bulk checks (all modes' points unpacked at
once, every agent's probability sum in one pass): the same message as item by item, and
every problem still named where it is."""

import msgpack
import numpy as np
import pytest

from giveway.bench.cores import core_bench
from giveway.schemas import SchemaError, decode, encode, v2


@pytest.fixture(scope="module")
def message() -> v2.PredictedObjects:
    bench = core_bench(100)
    for k in range(3):
        objects = bench.scene.objects(0.1 * k)
        result = bench.predictor.step(objects.objects, 0.1 * k)
    from giveway.services.prediction.wire import to_v2_message

    return to_v2_message(result, objects.objects, stamp=0.2, source_seq=2, map_ref=v2.MapRef.of(bench.lanes))


def _payload(data: bytes) -> dict:
    return msgpack.unpackb(data, raw=False)["payload"]


def test_bulk_decoding_gives_the_item_by_item_message(message) -> None:
    data = encode(message, seq=2, source="test")
    decoded = decode(data, v2.PredictedObjects)
    item_by_item = v2.PredictedObjects.model_validate(_payload(data))
    assert decoded == item_by_item == message
    trajectories = [m.trajectory for o in decoded.objects for m in o.modes]
    assert len(trajectories) >= 100
    assert all(t.dtype == np.float64 and t.shape[1] == 5 and not t.flags.writeable for t in trajectories)
    assert len({id(t.base) for t in trajectories}) == 1  # views of one buffer


def test_a_bad_sum_among_many_agents_is_named_by_its_agent(message) -> None:
    body = msgpack.unpackb(encode(message, seq=2, source="test"), raw=False)
    body["payload"]["objects"][57]["modes"][0]["probability"] = 0.0 if len(message.objects[57].modes) > 1 else 0.5
    with pytest.raises(SchemaError) as info:
        decode(msgpack.packb(body, use_bin_type=True), v2.PredictedObjects)
    assert info.value.field == "payload.objects[57]" and "sum to" in info.value.problem


@pytest.mark.parametrize(("cut", "problem"), [(3, "not a whole number"), (None, "points; a trajectory has")])
def test_bad_packed_points_among_many_modes_are_named_by_their_mode(message, cut, problem) -> None:
    body = msgpack.unpackb(encode(message, seq=2, source="test"), raw=False)
    packed = body["payload"]["objects"][40]["modes"][0]["trajectory"]
    body["payload"]["objects"][40]["modes"][0]["trajectory"] = packed[:-cut] if cut else b""
    with pytest.raises(SchemaError) as info:
        decode(msgpack.packb(body, use_bin_type=True), v2.PredictedObjects)
    assert info.value.field == "payload.objects[40].modes[0].trajectory" and problem in info.value.problem


def test_a_bad_point_among_many_modes_is_named_by_its_row(message) -> None:
    body = msgpack.unpackb(encode(message, seq=2, source="test"), raw=False)
    rows = np.frombuffer(body["payload"]["objects"][66]["modes"][0]["trajectory"], dtype="<f8").reshape(-1, 5).copy()
    rows[4, 2] = np.nan
    body["payload"]["objects"][66]["modes"][0]["trajectory"] = rows.tobytes()
    with pytest.raises(SchemaError) as info:
        decode(msgpack.packb(body, use_bin_type=True), v2.PredictedObjects)
    assert "objects[66].modes[0].trajectory[4]: y = nan is not a finite number" in info.value.problem
