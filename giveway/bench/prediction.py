"""``giveway bench prediction``: the prediction core against the per-particle reference loop.

Both run the same synthetic grid-of-roads traffic (built in code) for the same cycles, each
on its own predictor. Each first drives the whole run once untimed, so its lane-sequence
caches are as warm as in a long-running service that has seen these lanes before; then the
same run again, 1000 s later (every track starts afresh), is timed cycle by cycle, its first
``--warmup`` cycles excepted. The timed runs are interleaved in turns of ``--block`` cycles
(core cycles 0-9, reference 0-9, reference 10-19, core 10-19, ...), so both meet the same
machine state within about a second: on a shared VM whose speed drifts from second to
second, timing one whole run after the other let that drift land on the ratio. Turns rather
than alternation every cycle because a core cycle right after a reference cycle runs on
caches the reference has filled; with turns that costs the first cycles of each turn only
(see the prediction README, Benchmark).
"""

import argparse
import copy
import gc
import json
import time
from pathlib import Path

import numpy as np

from giveway.bench.stalls import measure_stalls
from giveway.services.prediction.params import PredictionParams
from giveway.services.prediction.predictor import Predictor, build_graph
from giveway.services.prediction.reference import ReferencePredictor
from giveway.testing.prediction_scenes import GridTraffic, grid_map


def _positive_seconds(text: str) -> float:
    """A duration [s] above 0 (the pause rate is a count over it)."""
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"{text} s: the busy loop must run for more than 0 s")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--agents", default="10,50,100,200", help="comma-separated agent counts")
    parser.add_argument("--particles", type=int, default=50, help="particles per track")
    parser.add_argument(
        "--cycles",
        type=int,
        default=200,
        help="timed cycles per agent count (p99 of fewer than 100 is their maximum)",
    )
    parser.add_argument("--warmup", type=int, default=5, help="untimed cycles at the start of the timed run")
    parser.add_argument("--grid", type=int, default=6, help="junctions per side of the synthetic grid map")
    parser.add_argument(
        "--block",
        type=int,
        default=10,
        help="cycles core and reference run in turn (1: they alternate every cycle)",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="times the timed run is repeated from the same warmed state (best: each cycle's fastest)",
    )
    parser.add_argument(
        "--stall-seconds",
        type=_positive_seconds,
        default=2.0,
        help="[s] the busy loop that counts the machine's pauses before each agent count",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", dest="json_out", default=None, help="write the results as JSON here")


def _time(
    predictors: tuple[Predictor, ...], lists: list, *, warmup: int, block: int, repeats: int = 1
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per predictor, wall-clock and thread CPU milliseconds per timed cycle, one row per
    repeat: (repeats, cycles). CPU time tells a busy machine from a slow core (other
    processes inflate the first, hardly the second). The predictors take turns, ``block``
    cycles each, on the same cycles (the one starting a turn rotates), so that all of them
    meet the same machine state within about a second. Each repeat times the same run again
    from the same warmed state (a copy of it), so a cycle's repeats do the same work and
    differ only by what the machine did meanwhile."""
    for predictor in predictors:
        for ol in lists:
            predictor.step(ol.objects, ol.stamp)
    warmed = copy.deepcopy(predictors) if repeats > 1 else predictors
    timed = [ol.model_copy(update={"stamp": ol.stamp + 1000.0}) for ol in lists]
    n = len(predictors)
    wall = [np.zeros((repeats, len(timed) - warmup)) for _ in range(n)]
    cpu = [np.zeros((repeats, len(timed) - warmup)) for _ in range(n)]
    for r in range(repeats):
        run = predictors if r == 0 else copy.deepcopy(warmed)
        gc.collect()  # a copy's garbage is the bench's, not a cycle's
        for b, k0 in enumerate(range(0, len(timed), block)):
            for i in [(b + j) % n for j in range(n)]:
                for k in range(k0, min(k0 + block, len(timed))):
                    w0, c0 = time.perf_counter(), time.thread_time()
                    run[i].step(timed[k].objects, timed[k].stamp)
                    if k >= warmup:
                        wall[i][r, k - warmup] = (time.perf_counter() - w0) * 1e3
                        cpu[i][r, k - warmup] = (time.thread_time() - c0) * 1e3
    return list(zip(wall, cpu, strict=True))


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99))}


def run(args: argparse.Namespace) -> int:
    lanes = grid_map(args.grid)
    params = PredictionParams(seed=args.seed, particles=args.particles)
    waypoints = sum(len(ln.waypoints) for ln in lanes.lanes)
    print(
        f"grid map {args.grid}x{args.grid}: {len(lanes.lanes)} lanes, {waypoints} waypoints; "
        f"{args.particles} particles, {args.warmup}+{args.cycles} cycles at 10 Hz, warm caches, "
        f"{args.repeats} repeats"
    )
    print(
        f"core and reference in turns of {args.block} cycles; ms per cycle, wall clock, every repeat's "
        "cycles; best: each cycle's fastest repeat; ratio: ref p50 / core p50; cpu: p50 of the "
        "thread's CPU time, and its ratio"
    )
    print(
        f"{'agents':>6} {'modes':>6} {'core p50':>9} {'core p99':>9} {'best p99':>9} "
        f"{'ref p50':>9} {'ref p99':>9} {'ratio':>6} {'core cpu':>9} {'ref cpu':>9} {'ratio':>6} {'paused':>7}"
    )
    results: dict[str, dict] = {}
    machine: dict[str, dict] = {}
    for n in [int(a) for a in args.agents.split(",") if a.strip()]:
        traffic = GridTraffic(lanes, n, seed=args.seed + 1)
        lists = [traffic.objects(0.1 * k) for k in range(args.warmup + args.cycles)]
        core = Predictor(params, build_graph(lanes, None, params))
        ref = ReferencePredictor(params, build_graph(lanes, None, params))
        stalls = measure_stalls(args.stall_seconds)
        (core_ms, core_cpu), (ref_ms, ref_cpu) = _time(
            (core, ref), lists, warmup=args.warmup, block=args.block, repeats=args.repeats
        )
        modes = sum(len(a.modes) for a in core.step(lists[-1].objects, lists[-1].stamp + 1000.1).agents)
        row = {
            "core_ms": _stats(core_ms),
            "reference_ms": _stats(ref_ms),
            "core_best_ms": _stats(core_ms.min(axis=0)),
            "reference_best_ms": _stats(ref_ms.min(axis=0)),
            "core_cpu_ms": {"p50": float(np.median(core_cpu))},
            "reference_cpu_ms": {"p50": float(np.median(ref_cpu))},
            "repeats": args.repeats,
        }
        row["ratio"] = row["reference_ms"]["p50"] / row["core_ms"]["p50"]
        row["cpu_ratio"] = row["reference_cpu_ms"]["p50"] / row["core_cpu_ms"]["p50"]
        # the share of core cycles the machine's pauses alone would lengthen
        row["core_paused_share"] = stalls.hit_share(row["core_ms"]["p50"])
        results[str(n)] = row
        machine[str(n)] = stalls.summary()
        print(
            f"{n:>6} {modes:>6} {row['core_ms']['p50']:>9.2f} {row['core_ms']['p99']:>9.2f} "
            f"{row['core_best_ms']['p99']:>9.2f} "
            f"{row['reference_ms']['p50']:>9.2f} {row['reference_ms']['p99']:>9.2f} "
            f"{row['ratio']:>6.1f} {row['core_cpu_ms']['p50']:>9.2f} "
            f"{row['reference_cpu_ms']['p50']:>9.2f} {row['cpu_ratio']:>6.1f} "
            f"{100 * row['core_paused_share']:>6.1f}%"
        )
        print(f"       {stalls.line()}")
    if args.json_out:
        Path(args.json_out).write_text(json.dumps({"agents": results, "machine": machine}, indent=2))
        print(f"wrote {args.json_out}")
    return 0
