"""PredictedObjects v1, v2 and v3 in one process: build from the prediction core's result,
encode, decode and validate (v3: and its agents one by one, as the decider reads them), on
the benchmark's synthetic scene (as `giveway bench`).

    python benchmarks/prediction_wire.py --agents 100,500 --repeat 50
"""

import argparse
import functools
import time

import numpy as np

from giveway.bench.cores import core_bench
from giveway.schemas import decode, encode, v1, v2, v3
from giveway.services.prediction.wire import to_message, to_v1_message, to_v2_message


def _p50_ms(fn, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.percentile(times, 50))


def _read(data: bytes, model: type) -> object:
    message = decode(data, model)
    if model is v3.PredictedObjects:
        message.objects  # noqa: B018 - the agents one by one, as the decider reads them
    return message


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", default="100", help="comma-separated agent counts")
    parser.add_argument("--repeat", type=int, default=50)
    args = parser.parse_args()
    head = ("agents", "modes", "ver", "bytes", "build", "encode", "decode", "total")
    print(" ".join(f"{h:>7}" for h in head), " [ms, p50]")
    for n in (int(a) for a in args.agents.split(",")):
        bench = core_bench(n)
        scene, predictor = bench.scene, bench.predictor
        for k in range(4):  # a few cycles: tracks and their modes settle
            objects = scene.objects(0.1 * k)
            result = predictor.step(objects.objects, objects.stamp)
        modes = sum(len(a.modes) for a in result.agents)
        versions = (("v1", to_v1_message, v1.PredictedObjects), ("v2", to_v2_message, v2.PredictedObjects),
                    ("v3", to_message, v3.PredictedObjects))
        for name, build, model in versions:
            built = functools.partial(build, result, objects.objects, stamp=objects.stamp, source_seq=1)
            message = built()
            encoded = functools.partial(encode, message, seq=1, source="prediction")
            data = encoded()
            decoded = functools.partial(_read, data, model)
            assert decoded() == message
            b, e, d = (_p50_ms(fn, args.repeat) for fn in (built, encoded, decoded))
            row = (n, modes, name, len(data), f"{b:.3f}", f"{e:.3f}", f"{d:.3f}", f"{b + e + d:.3f}")
            print(" ".join(f"{c:>7}" for c in row))


if __name__ == "__main__":
    main()
