"""PredictedObjects v3 (columns): the same content as v2, every bad column named by its
problem, and the agents read one by one as v2's."""

from dataclasses import replace

import msgpack
import numpy as np
import pytest

from giveway.bench.cores import core_bench
from giveway.runtime.params import load_params
from giveway.schemas import SchemaError, decode, encode, v2, v3
from giveway.services.prediction.wire import to_message, to_v2_message
from giveway.services.yield_decider import core as decider_core
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.testing import decider_scenes as scenes


@pytest.fixture(scope="module")
def cycle():
    """A 60-agent cycle of the benchmark's scene, as v2 and as v3."""
    bench = core_bench(60)
    for k in range(4):
        objects = bench.scene.objects(0.1 * k)
        result = bench.predictor.step(objects.objects, objects.stamp)
    ref = v2.MapRef.of(bench.lanes)
    args = dict(stamp=objects.stamp, source_seq=3, map_ref=ref)
    return to_v2_message(result, objects.objects, **args), to_message(result, objects.objects, **args)


def _same_agents(old: v2.PredictedObjects, new: v3.PredictedObjects) -> None:
    assert len(old.objects) == len(new.objects)
    for a, b in zip(old.objects, new.objects, strict=True):
        assert a.object.model_dump() == b.object._asdict()
        assert a.lane_ids == b.lane_ids and len(a.modes) == len(b.modes)
        for m, n in zip(a.modes, b.modes, strict=True):
            assert (m.kind, m.probability, m.lane_ids) == (n.kind, n.probability, n.lane_ids)
            assert np.array_equal(m.trajectory, n.trajectory) and not n.trajectory.flags.writeable


def test_v3_carries_what_v2_carries_and_round_trips(cycle):
    old, new = cycle
    _same_agents(old, new)
    assert (new.stamp, new.source_stamp, new.source_seq, new.map) == (old.stamp, old.source_stamp, 3, old.map)
    assert new == v3.from_v2(old)
    data = encode(new, seq=1, source="p")
    back = decode(data, v3.PredictedObjects)
    assert back == new and encode(back, seq=1, source="p") == data
    _same_agents(old, back)
    assert len(data) < len(encode(old, seq=1, source="p"))


def test_an_empty_message_has_no_agents():
    empty = v3.from_v2(v2.PredictedObjects(stamp=1.0, source_stamp=1.0, source_seq=0, objects=[]))
    assert decode(encode(empty, seq=1, source="p"), v3.PredictedObjects).objects == []


def test_the_decider_decides_the_same_on_v2_and_on_v3():
    params = load_params(DeciderParams, DEFAULT_PARAMS, ["list_filtered_agents=true"])
    kinds = set()
    for scene in (scenes.figure4(), *(scenes.crowded(40, seed) for seed in range(4))):
        inputs = scene.inputs()  # v3
        p = inputs.predictions
        old = v2.PredictedObjects(
            stamp=p.stamp, source_stamp=p.source_stamp, source_seq=p.source_seq, map=p.map, objects=scene.agents
        )
        a, _ = decider_core.decide(inputs, DeciderState(), params, p.stamp)
        b, _ = decider_core.decide(replace(inputs, predictions=old), DeciderState(), params, p.stamp)
        assert a == b
        kinds |= {v.verdict for v in a.decision.agents}
    assert {"collision", "no_conflict"} <= kinds


def _payload(msg: v3.PredictedObjects) -> dict:
    return msgpack.unpackb(encode(msg, seq=1, source="p"), raw=False)


def _broken(msg: v3.PredictedObjects, **changes) -> bytes:
    body = _payload(msg)
    for name, change in changes.items():
        body["payload"][name] = change(body["payload"][name])
    return msgpack.packb(body, use_bin_type=True)


def _column(dtype: str, edit):
    """A change of a packed column: its values, edited."""

    def change(data: bytes) -> bytes:
        values = np.frombuffer(data, dtype=dtype).copy()
        edit(values)
        return values.tobytes()

    return change


def _f8(edit):
    return _column("<f8", edit)


def _i4(edit):
    return _column("<i4", edit)


def _set(index, value):
    def edit(values):
        values[index] = value

    return edit


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"points": _f8(_set(7, np.nan))}, "points[1] (mode 0, row 1): y = nan is not a finite number"),
        ({"points": _f8(_set(5, -1.0))}, "t = -1.0 s is before the previous point's 0.0 s"),
        ({"points": _f8(_set(0, -0.5))}, "points[0] (mode 0, row 0): t = -0.5 s is negative"),
        ({"points": lambda b: b[:-3]}, "not a whole number of 40-byte rows"),
        ({"points": lambda b: b[:-40]}, "point_counts add up to"),
        ({"states": _f8(_set(4, 101.0))}, "states[0].v = 101.0, not [-5.0, 100.0]"),
        ({"states": _f8(_set(8 + 5, 0.0))}, "states[1].width = 0.0, not (0.0, 5.0]"),
        ({"states": _f8(_set(0, np.inf))}, "states[0].x = inf is not a finite number"),
        ({"track_ids": _i4(_set(2, -4))}, "track_ids[2] = -4 is negative"),
        ({"probabilities": _f8(_set(0, 0.5))}, "mode probabilities sum to 0.5000, not 1"),
        ({"probabilities": _f8(_set(0, 1.5))}, "probabilities[0] = 1.5, not in [0, 1]"),
        ({"mode_counts": _i4(_set(0, 0))}, "mode_counts[0] = 0, not 1 to 16"),
        ({"lane_counts": _i4(_set(0, 3))}, "lane_counts add up to"),
        ({"object_classes": lambda c: c[:-1]}, "object_classes has"),
        ({"kinds": lambda k: ["sideways", *k[1:]]}, "kinds[0]: Input should be"),
        ({"mode_lane_ids": lambda ids: ["", *ids[1:]]}, "mode_lane_ids[0]: String should have at least 1 character"),
        ({"states": lambda b: "0.0"}, "expected packed <f8 values (msgpack bin, n x 8), got str"),
    ],
)
def test_a_bad_column_is_refused_and_named(cycle, changes, needle):
    _, msg = cycle
    with pytest.raises(SchemaError) as err:
        decode(_broken(msg, **changes), v3.PredictedObjects)
    assert needle in str(err.value), str(err.value)


def test_too_many_agents_are_refused(cycle):
    _, msg = cycle
    copies = 1000 // len(msg.track_ids) + 1
    changes = {name: (lambda v, copies=copies: v * copies) for name in
               ("track_ids", "states", "object_classes", "turn_signals", "lane_counts", "lane_ids", "mode_counts",
                "kinds", "probabilities", "mode_lane_counts", "mode_lane_ids", "point_counts", "points")}
    with pytest.raises(SchemaError, match="1000"):
        decode(_broken(msg, **changes), v3.PredictedObjects)


def test_columns_built_in_python_keep_their_kind():
    good = dict(
        stamp=0.0, source_stamp=0.0, source_seq=0, track_ids=np.array([1]), states=np.ones((1, 8)),
        object_classes=["car"], turn_signals=[None], lane_counts=np.array([0]), lane_ids=[],
        mode_counts=np.array([1]), kinds=["forward"], probabilities=np.array([1.0]),
        mode_lane_counts=np.array([0]), mode_lane_ids=[], point_counts=np.array([1]), points=np.zeros((1, 5)),
    )
    assert v3.PredictedObjects(**good).objects[0].object.track_id == 1
    for name, value, needle in (
        ("track_ids", np.array([1.5]), "integer array"),
        ("track_ids", np.array([2**40]), "values outside"),
        ("states", np.ones((1, 7)), "(n, 8) array"),
        ("states", np.ones(8), "(n, 8) array, got shape (8,)"),
        ("track_ids", np.array(3), "one-dimensional array, got shape ()"),
        ("probabilities", np.array(["x"]), "numeric array"),
    ):
        with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace(")", r"\)")):
            v3.PredictedObjects(**{**good, name: value})
