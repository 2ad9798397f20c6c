"""What each hop of the pipeline costs besides compute, in one process: per agent count,
the CPU time (thread time, so other processes on the machine barely show) of building,
encoding, decoding and validating every message of a cycle, beside the three cores, on the
synthetic scene `giveway bench` uses. The garbage collector is settled as the services
settle it (giveway.runtime.Node.settle).

    python benchmarks/hop_costs.py --agents 100,500 --cycles 30

The same split inside the running services: `GIVEWAY_LOG_LEVEL=debug` makes every node log
`handled` (decode_ms, wait_ms, handler_ms, handler_cpu_ms) and `published` (encode_ms,
put_ms) per sample; `giveway bench` prints each stage's span between its hops.
"""

import argparse
import gc
import time

import numpy as np

from giveway.bench.cores import core_bench
from giveway.runtime.node import settle_gc
from giveway.schemas import decode_envelope, encode, v1, v2, v3
from giveway.services.fsm.machine import transition as fsm_transition
from giveway.services.fsm.node import behavior_message, decision_from_message
from giveway.services.fsm.types import FsmState
from giveway.services.fsm.types import Inputs as FsmInputs
from giveway.services.prediction.wire import to_message
from giveway.services.yield_decider import core as decider_core
from giveway.services.yield_decider.inputs import DeciderInputs, DeciderState

# (hop or stage, step): in pipeline order; "compute" rows are the cores, the rest overhead
STEPS = (
    ("perception/objects", "encode"),
    ("perception/objects", "decode+validate"),
    ("prediction", "compute"),
    ("prediction/objects", "build"),
    ("prediction/objects", "encode"),
    ("prediction/objects", "decode+validate+agents"),
    ("decider", "compute+verdicts"),
    ("decision/yield", "encode"),
    ("decision/yield", "decode+validate"),
    ("fsm", "compute+build"),
    ("behavior/state", "encode"),
    ("behavior/state", "decode+validate"),
)


def measure(n: int, cycles: int) -> dict[tuple[str, str], list[float]]:
    bench = core_bench(n)
    scene, lanes, stops, route = bench.scene, bench.lanes, bench.stop_lines, bench.route
    dp, fp, predictor = bench.decider, bench.fsm, bench.predictor
    d_state, f_state = DeciderState(), FsmState()
    threshold = gc.get_threshold()
    settle_gc()
    times: dict[tuple[str, str], list[float]] = {s: [] for s in STEPS}
    clock = {"at": 0.0, "measured": False}

    def lap(step: tuple[str, str]) -> None:
        now = time.thread_time()
        if clock["measured"]:
            times[step].append((now - clock["at"]) * 1e3)
        clock["at"] = now

    try:
        for k in range(cycles + 3):
            stamp = 0.1 * k
            objects, ego = scene.objects(stamp), scene.ego(stamp)
            clock["at"], clock["measured"] = time.thread_time(), k >= 3  # the first cycles fill caches

            data = encode(objects, seq=k, source="bench")
            lap(STEPS[0])
            received = decode_envelope(data, v1.ObjectList)
            lap(STEPS[1])
            result = predictor.step(received.message.objects, stamp)
            lap(STEPS[2])
            predicted = to_message(
                result, received.message.objects, stamp=stamp, source_seq=received.seq, map_ref=v2.MapRef.of(lanes)
            )
            lap(STEPS[3])
            data = encode(predicted, seq=k, source="prediction")
            lap(STEPS[4])
            predicted = decode_envelope(data, v3.PredictedObjects).message
            predicted.objects  # noqa: B018 - the agents one by one, as the decider reads them
            lap(STEPS[5])
            inputs = DeciderInputs(predicted, ego, route, stops, lanes)
            decision, d_state = decider_core.decide(inputs, d_state, dp, stamp)
            lap(STEPS[6])
            data = encode(decision, seq=k, source="yield_decider")
            lap(STEPS[7])
            decision = decode_envelope(data, v1.YieldDecision).message
            lap(STEPS[8])
            f_inputs = FsmInputs(decision=decision_from_message(decision), ego_speed=ego.speed)
            f_state, out = fsm_transition(f_state, f_inputs, fp, stamp)
            state = behavior_message(out, stamp, (decision.source_stamp, decision.source_seq))
            lap(STEPS[9])
            data = encode(state, seq=k, source="fsm")
            lap(STEPS[10])
            decode_envelope(data, v1.BehaviorState)
            lap(STEPS[11])
    finally:
        gc.set_threshold(*threshold)
        gc.unfreeze()
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", default="100,500", help="comma-separated agent counts")
    parser.add_argument("--cycles", type=int, default=30)
    args = parser.parse_args()
    for n in (int(a) for a in args.agents.split(",")):
        times = measure(n, args.cycles)
        print(f"{n} agents, CPU ms per cycle (p50 / p99)")
        overhead = compute = 0.0
        for (hop, step), values in times.items():
            p50, p99 = np.percentile(values, 50), np.percentile(values, 99)
            print(f"  {hop:20s} {step:18s} {p50:7.3f} / {p99:7.3f}")
            if step.startswith("compute"):
                compute += p50
            else:
                overhead += p50
        print(f"  {'sum of p50':39s} compute {compute:.3f}, everything else {overhead:.3f}")


if __name__ == "__main__":
    main()
