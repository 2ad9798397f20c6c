"""Core results to PredictedObjects: v2 (the pipeline's) carries the core's arrays as they
are, v1 (``publish_v1``) the same information as 5-tuples."""

import numpy as np
import pytest
from pydantic import ValidationError

from giveway.schemas import decode, encode, v1, v2
from giveway.services.prediction.core import ModePrediction, Predictor, build_graph
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.synthetic import GridTraffic, grid_map
from giveway.services.prediction.wire import to_message, to_v1_message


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


def test_v2_carries_the_cores_trajectories_bit_for_bit_through_the_wire(cycle):
    result, ol = cycle
    msg = to_message(result, ol.objects, stamp=ol.stamp, source_seq=5)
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
    new = encode(to_message(result, ol.objects, stamp=ol.stamp, source_seq=5), seq=1, source="p")
    old = encode(to_v1_message(result, ol.objects, stamp=ol.stamp, source_seq=5), seq=1, source="p")
    assert len(new) < len(old)


def test_v1_message_carries_the_same_information(cycle):
    result, ol = cycle
    new = to_message(result, ol.objects, stamp=ol.stamp, source_seq=5)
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
        to_message(type(result)([broken], []), ol.objects, stamp=ol.stamp, source_seq=9)
