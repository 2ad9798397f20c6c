"""Core results to PredictedObjects: v2 (the pipeline's) carries the core's arrays as they
are, v1 (``publish_v1``) the same information as 5-tuples."""

import numpy as np
import pytest
from pydantic import ValidationError

from giveway.schemas import decode, decode_envelope, encode, v1, v2
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.predictor import Predictor, build_graph
from giveway.services.prediction.results import ModePrediction
from giveway.services.prediction.wire import to_v1_message, to_v2_message
from giveway.testing.prediction_scenes import GridTraffic, grid_map


@pytest.fixture(scope="module")
def cycle():
    lanes = grid_map(4, spacing=80.0)
    params = PredictionParams(seed=3, particles=20)
    predictor = Predictor(params, build_graph(lanes, None, params))
    traffic = GridTraffic(lanes, 25, seed=4)
    for k in range(3):
        ol = traffic.objects(0.1 * k)
        result = predictor.step(ol.objects, ol.stamp)
    return result, ol


def test_message_of_busy_grid_revalidates(cycle):
    """Every agent of a busy grid, most with several modes, survives a full re-validation.
    (A NaN point in a core mode raising: test_a_bad_core_mode_raises_with_where_and_what.)"""
    result, ol = cycle
    msg = to_v2_message(result, ol.objects, stamp=ol.stamp, source_seq=5)
    again = v2.PredictedObjects.model_validate(msg.model_dump())
    assert again == msg and len(again.objects) == len(ol.objects) == 25
    assert sum(len(o.modes) for o in again.objects) > len(again.objects)


def test_v2_carries_the_cores_trajectories_bit_for_bit_through_the_wire(cycle):
    result, ol = cycle
    msg = to_v2_message(result, ol.objects, stamp=ol.stamp, source_seq=5)
    back = decode(encode(msg, seq=1, source="prediction"), v2.PredictedObjects)
    assert back == msg and (back.stamp, back.source_stamp, back.source_seq) == (ol.stamp, ol.stamp, 5)
    modes = [m for a in result.agents for m in a.modes]
    received = [m for o in back.objects for m in o.modes]
    assert len(modes) == len(received) > len(result.agents)
    for core_mode, wire_mode in zip(modes, received, strict=True):
        assert wire_mode.trajectory.tobytes() == np.ascontiguousarray(core_mode.trajectory, dtype="<f8").tobytes()
        assert (wire_mode.kind, wire_mode.lane_ids) == (core_mode.kind, list(core_mode.lane_ids))


def test_v2_is_smaller_on_the_wire_than_v1(cycle):
    result, ol = cycle
    new = encode(to_v2_message(result, ol.objects, stamp=ol.stamp, source_seq=5), seq=1, source="p")
    old = encode(to_v1_message(result, ol.objects, stamp=ol.stamp, source_seq=5), seq=1, source="p")
    assert len(new) < len(old)


def test_v1_message_carries_the_same_information(cycle):
    result, ol = cycle
    new = to_v2_message(result, ol.objects, stamp=ol.stamp, source_seq=5)
    old = to_v1_message(result, ol.objects, stamp=ol.stamp, source_seq=5)
    assert v1.PredictedObjects.model_validate(old.model_dump()) == old
    assert (old.stamp, old.source_stamp, old.source_seq) == (new.stamp, new.source_stamp, new.source_seq)
    for a, b in zip(old.objects, new.objects, strict=True):
        assert (a.object, a.lane_ids) == (b.object, b.lane_ids)
        for m, n in zip(a.modes, b.modes, strict=True):
            assert (m.kind, m.probability, m.lane_ids) == (n.kind, n.probability, n.lane_ids)
            assert np.array_equal(np.array(m.trajectory), n.trajectory)


@pytest.mark.parametrize(("row", "column", "value", "expected"), [
    (3, 1, np.nan, "objects[0].modes[0].trajectory[3]: x = nan is not a finite number"),
    (0, 0, -0.25, "objects[0].modes[0].trajectory[0]: t = -0.25 s is negative"),
])
def test_a_bad_core_mode_raises_with_where_and_what(cycle, row, column, value, expected):
    result, ol = cycle
    agent = result.agents[0]
    bad = agent.modes[0].trajectory.copy()
    bad[row, column] = value
    broken = agent._replace(modes=(ModePrediction("forward", 1.0, (), bad),))
    with pytest.raises(ValidationError, match=expected.replace("[", r"\[").replace("]", r"\]")):
        to_v2_message(type(result)([broken], []), ol.objects, stamp=ol.stamp, source_seq=9)


def _validated(result, ol, **kw):
    """What to_v2_message gives when it validates every item: the reference for its fast path."""
    from giveway.services.prediction.wire import _validated_message

    return _validated_message(
        result,
        ol.objects,
        stamp=kw.get("stamp", ol.stamp),
        source_seq=kw.get("source_seq", 5),
        map_ref=kw.get("map_ref"),
    )


def test_v2_assembled_from_bulk_checks_equals_the_validated_message_byte_for_byte(cycle):
    from giveway.services.prediction.wire import _checked_message

    result, ol = cycle
    assert _checked_message(result, ol.objects, stamp=ol.stamp, source_seq=5) is not None  # the fast path is taken
    fast, full = to_v2_message(result, ol.objects, stamp=ol.stamp, source_seq=5), _validated(result, ol)
    assert fast == full
    assert encode(fast, seq=1, source="p") == encode(full, seq=1, source="p")
    assert v2.PredictedObjects.model_validate(fast.model_dump()) == fast
    for mode in (m for o in fast.objects for m in o.modes):
        assert mode.trajectory.dtype == np.dtype("<f8") and not mode.trajectory.flags.writeable
        with pytest.raises(ValueError):
            mode.trajectory[0, 0] = 1.0


def test_v2_carries_the_map_it_was_predicted_on_the_same_on_both_paths(cycle):
    result, ol = cycle
    ref = v2.MapRef(map_id="grid", content_hash="0123456789abcdef")
    fast = to_v2_message(result, ol.objects, stamp=ol.stamp, source_seq=5, map_ref=ref)
    full = _validated(result, ol, map_ref=ref)
    assert fast.map == ref and fast == full
    assert encode(fast, seq=1, source="p") == encode(full, seq=1, source="p")
    decoded = decode_envelope(encode(fast, seq=1, source="p"), v2.PredictedObjects).message
    assert decoded.map == ref
    assert to_v2_message(result, ol.objects, stamp=ol.stamp, source_seq=5).map is None


def test_v2_does_not_share_the_cores_arrays(cycle):
    result, ol = cycle
    core = result.agents[0].modes[0].trajectory
    before = core.copy()
    msg = to_v2_message(result, ol.objects, stamp=ol.stamp, source_seq=5)
    assert not np.shares_memory(msg.objects[0].modes[0].trajectory, core)
    assert np.array_equal(msg.objects[0].modes[0].trajectory, before)


def _with_mode(result, **change):
    agent = result.agents[0]
    modes = (agent.modes[0]._replace(**change), *agent.modes[1:])
    return type(result)([agent._replace(modes=modes), *result.agents[1:]], [])


def _bad_points(result, row, column, value):
    bad = result.agents[0].modes[0].trajectory.copy()
    bad[row, column] = value
    return _with_mode(result, trajectory=bad)


# Each breaks one thing v2's validators check: the fast path must refuse it, and full
# validation must then raise the schema's own error.
BROKEN = {
    "nan point": lambda r: _bad_points(r, 2, 3, np.nan),
    "inf speed": lambda r: _bad_points(r, 1, 4, np.inf),
    "negative first t": lambda r: _bad_points(r, 0, 0, -1.0),
    "t goes back": lambda r: _bad_points(r, 5, 0, 0.0),
    "unknown kind": lambda r: _with_mode(r, kind="reverse"),
    "nan probability": lambda r: _with_mode(r, probability=float("nan")),
    "probabilities off": lambda r: _with_mode(r, probability=0.0),
    "empty lane id": lambda r: _with_mode(r, lane_ids=("",)),
    "long lane id": lambda r: _with_mode(r, lane_ids=("x" * 129,)),
    "lane id not a str": lambda r: _with_mode(r, lane_ids=(7,)),
    "bool trajectory": lambda r: _with_mode(r, trajectory=np.ones((4, 5), dtype=bool)),
    "wrong shape": lambda r: _with_mode(r, trajectory=np.zeros((4, 4))),
    "no points": lambda r: _with_mode(r, trajectory=np.zeros((0, 5))),
    "too many points": lambda r: _with_mode(r, trajectory=np.zeros((201, 5))),
    "a list, not an array": lambda r: _with_mode(r, trajectory=[[0.0] * 5]),
}


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_v2_fast_path_refuses_what_the_schema_refuses(cycle, name):
    from giveway.services.prediction.wire import _checked_message

    result, ol = cycle
    broken = BROKEN[name](result)
    assert _checked_message(broken, ol.objects, stamp=ol.stamp, source_seq=5) is None
    with pytest.raises(ValidationError) as fast:
        to_v2_message(broken, ol.objects, stamp=ol.stamp, source_seq=5)
    with pytest.raises(ValidationError) as full:
        _validated(broken, ol)
    assert str(fast.value) == str(full.value)


@pytest.mark.parametrize(("stamp", "source_seq"), [(-0.1, 5), (float("nan"), 5), (1.0, -1), (1.0, 2.5)])
def test_v2_fast_path_refuses_bad_stamps_and_seqs(cycle, stamp, source_seq):
    result, ol = cycle
    with pytest.raises(ValidationError):
        to_v2_message(result, ol.objects, stamp=stamp, source_seq=source_seq)


@pytest.mark.parametrize("stamp", [3, np.float64(0.25)])
def test_v2_values_the_fast_path_leaves_to_validation_still_give_the_same_message(cycle, stamp):
    result, ol = cycle
    msg = to_v2_message(result, ol.objects, stamp=stamp, source_seq=5)
    assert msg == _validated(result, ol, stamp=stamp)
    assert type(msg.stamp) is float and msg.stamp == float(stamp)
    ints = _with_mode(result, trajectory=np.arange(10).repeat(5).reshape(10, 5))
    assert to_v2_message(ints, ol.objects, stamp=1.0, source_seq=5) == _validated(ints, ol, stamp=1.0)
    assert to_v2_message(result, ol.objects, stamp=1.0, source_seq=True).source_seq == 1  # pydantic's lax int
