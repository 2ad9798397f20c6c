"""The per-cycle messages equal what full validation gives, on the benchmark's own scene
(PredictedObjects v3 is checked in columns; a verdict the schema refuses still
raises its error); and the bench reads an answer's source_seq without decoding the message."""

import math

import msgpack
import pytest
from pydantic import ValidationError

from giveway.bench.cores import core_bench
from giveway.bench.pipeline import source_seq_of
from giveway.schemas import encode, v1, v2, v3
from giveway.services.prediction.wire import to_message
from giveway.services.yield_decider import core as decider_core
from giveway.services.yield_decider.evaluator import FollowerResult, PathResult
from giveway.services.yield_decider.inputs import DeciderInputs, DeciderState
from giveway.services.yield_decider.verdict import agent_verdict


@pytest.fixture(scope="module")
def cycles():
    bench = core_bench(60)
    scene, predictor = bench.scene, bench.predictor
    state, out = DeciderState(), []
    for k in range(8):
        stamp = 0.1 * k
        objects = scene.objects(stamp)
        predicted = to_message(
            predictor.step(objects.objects, stamp), objects.objects, stamp=stamp, source_seq=k,
            map_ref=v2.MapRef.of(bench.lanes),
        )
        inputs = DeciderInputs(predicted, scene.ego(stamp), bench.route, bench.stop_lines, bench.lanes)
        decision, state = decider_core.decide(inputs, state, bench.decider, stamp)
        out.append((predicted, decision))
    return out


def test_predictions_and_decisions_equal_their_validated_copies_on_the_wire(cycles):
    verdicts = set()
    for predicted, decision in cycles:
        for message, model in ((predicted, v3.PredictedObjects), (decision, v1.YieldDecision)):
            again = model.model_validate(message.model_dump())
            assert again == message
            assert encode(again, seq=1, source="t") == encode(message, seq=1, source="t")
        for verdict in decision.decision.agents:
            assert v1.AgentVerdict.model_validate(verdict.model_dump()).model_dump() == verdict.model_dump()
            verdicts.add(verdict.verdict)
    assert len(verdicts) >= 2  # the scene exercises more than one kind of verdict


def _obj(cycles):
    return cycles[0][0].objects[0]


_FOLLOWER = FollowerResult(follower=False, b=1.0, dtheta=0.5, s_along=3.0)


@pytest.mark.parametrize(
    ("verdict", "result", "field"),
    [
        ("collision", PathResult("voi", ttc=-0.5), "ttc"),
        ("collision", PathResult("voi", conflict_s=math.inf), "conflict_arc_length"),
        ("crashed", None, "verdict"),
    ],
)
def test_a_verdict_the_schema_refuses_still_raises_its_error(cycles, verdict, result, field):
    with pytest.raises(ValidationError, match=field):
        agent_verdict(_obj(cycles), _FOLLOWER, verdict, 0 if result is not None else None, result)


def test_a_verdict_keeps_the_values_validation_would_give(cycles):
    obj = _obj(cycles)
    got = agent_verdict(obj, _FOLLOWER, "no_conflict", 0, PathResult("voi", ttc=2.0, conflict_s=-1.0))
    expected = v1.AgentVerdict(
        track_id=obj.object.track_id, verdict="no_conflict", lateral_offset=1.0, heading_difference=0.5,
        mode_index=0, mode_kind=obj.modes[0].kind, probability=obj.modes[0].probability, ttc=2.0,
        conflict_arc_length=0.0,
    )
    assert got.model_dump() == expected.model_dump()


def test_source_seq_is_read_from_the_encoded_answers(cycles):
    predicted, decision = cycles[3]
    assert source_seq_of(encode(predicted, seq=99, source="prediction")) == predicted.source_seq == 3
    assert source_seq_of(encode(decision, seq=99, source="yield_decider")) == 3


@pytest.mark.parametrize(
    "data",
    [b"\xc1not msgpack", msgpack.packb([1, 2]), msgpack.packb({"payload": {"stamp": 1.0}}),
     msgpack.packb({"payload": {"source_seq": "7"}}), b""],
)
def test_source_seq_of_anything_else_is_none(data):
    assert source_seq_of(data) is None


def test_process_work_counts_cpu_and_context_switches_of_all_threads():
    import os
    import threading
    import time

    from giveway.bench.pipeline import ProcessWork

    work = ProcessWork(os.getpid())
    cpu0, switches0 = work.sample()

    def burn() -> None:
        deadline = time.thread_time() + 0.2
        while time.thread_time() < deadline:
            pass

    worker = threading.Thread(target=burn)  # another thread's CPU time counts too
    worker.start()
    worker.join()
    time.sleep(0.01)  # a voluntary context switch
    cpu1, switches1 = work.sample()
    # /proc counts CPU time in clock ticks (10 ms), sampled: 0.2 s of work shows as
    # 0.2 s give or take a few ticks, never as less than half of it
    assert cpu1 - cpu0 >= 0.1
    assert switches1 > switches0


def test_process_work_never_goes_back_when_threads_end():
    """The kernel forgets an ended thread's context switches; the sampler keeps what it saw
    of it, so a thread that ran between two samples and ended cannot lower the total."""
    import os
    import threading
    import time

    from giveway.bench.pipeline import ProcessWork

    work = ProcessWork(os.getpid())
    gone, started = threading.Event(), threading.Event()

    def switching() -> None:
        for _ in range(50):
            time.sleep(0.001)  # voluntary context switches, counted on this thread
        started.set()
        gone.wait()

    worker = threading.Thread(target=switching)
    worker.start()
    started.wait()
    _, seen = work.sample()  # the worker is alive: its switches are in
    gone.set()
    worker.join()
    _, after = work.sample()
    assert after >= seen
