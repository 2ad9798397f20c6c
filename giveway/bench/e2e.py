"""``giveway bench``: end-to-end latency of the real pipeline, its transport floor, the
compute of every stage, the decider's reference ratio and memory per service.

For each agent count it runs, in one process tree and one run:
1. compute: prediction, decider and FSM cores on the synthetic scene (p50/p99 ms);
2. end to end: ObjectList published → the BehaviorState answering it, through the
   prediction, decider and fsm processes (Zenoh peers, linked directly; the router only
   brokers discovery), with each process's CPU time and context switches per cycle;
3. the floor: the same hops and payload sizes through plain relays doing no work;
4. the decider's pure-Python reference on the same inputs (ratio, identical decisions);
5. RSS of every service, sampled each second (growth = last / first sample after warm-up);
6. the machine's own pauses: a busy loop's clock gaps > 1 ms (giveway.bench.stalls), which no
   software on this machine escapes and which land on every p99 beside them.
"""

import argparse
import gc
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from giveway.bench.cores import core_bench
from giveway.bench.floor import HOPS, measure_floor
from giveway.bench.pipeline import attach_recorder, run_pipeline, start_stack
from giveway.bench.stalls import measure_stalls
from giveway.runtime.node import settle_gc
from giveway.schemas import v2
from giveway.services.fsm.machine import transition as fsm_transition
from giveway.services.fsm.node import decision_from_message
from giveway.services.fsm.types import FsmState
from giveway.services.fsm.types import Inputs as FsmInputs
from giveway.services.prediction.wire import to_message
from giveway.services.yield_decider import core as decider_core
from giveway.services.yield_decider import reference as decider_reference
from giveway.services.yield_decider.inputs import DeciderInputs, DeciderState


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--agents", default="10,50,100,200,500", help="comma-separated agent counts")
    parser.add_argument("--rate", type=float, default=10.0, help="[Hz] ObjectList rate")
    parser.add_argument("--seconds", type=float, default=30.0, help="[s] measured per agent count")
    parser.add_argument("--json", dest="json_out", default=None, metavar="OUT")
    parser.add_argument("--plot", default=None, metavar="PNG", help="write e2e latency vs agents")
    parser.add_argument("--record", default=None, metavar="DIR",
                        help="attach a recorder (giveway record) writing DIR/<agents>.mcap during each run")
    parser.add_argument("--no-foxglove", dest="foxglove", action="store_false",
                        help="with --record: only the wire channels, no viewer channels")


def run(args: argparse.Namespace) -> int:
    counts = [int(a) for a in str(args.agents).split(",") if a.strip()]
    result: dict = {"agents": {}, "rss_mb": {}, "rss_growth": {}, "rate_hz": args.rate, "seconds": args.seconds}
    console = Console(stderr=True, width=max(Console(stderr=True).width, 150))
    with tempfile.TemporaryDirectory(prefix="giveway-bench-") as logdir:
        for n in counts:
            console.print(f"[bold]{n} agents[/]: compute, pipeline, floor ...")
            stalls = measure_stalls(2.0)
            compute, ratio, identical = measure_compute(n)
            stack = start_stack(str(Path(logdir) / str(n)))
            try:
                if args.record:
                    Path(args.record).mkdir(parents=True, exist_ok=True)
                    attach_recorder(stack, Path(args.record) / f"{n}.mcap", foxglove=args.foxglove)
                time.sleep(2.0)  # let the services open their sessions before the map is latched
                pipe = run_pipeline(stack, n, rate=args.rate, seconds=args.seconds)
                silent = [h for h in HOPS if h not in pipe.sizes]
                if silent:
                    raise RuntimeError(f"nothing was published on {silent}: see the service logs in {logdir}")
                sizes = [pipe.sizes[h] for h in HOPS]
                floor = measure_floor(stack.endpoint, sizes, rate=args.rate, seconds=args.seconds)
            finally:
                stack.stop()
            result["agents"][str(n)] = {
                "compute_ms": compute,
                "e2e_ms": {"p50": pipe.percentile(50), "p99": pipe.percentile(99),
                           "max": max(pipe.latencies_ms, default=float("nan"))},
                "floor_ms": {"p50": floor.percentile(50), "p99": floor.percentile(99)},
                "dropped": pipe.dropped,
                "sent": pipe.sent,
                "payload_bytes": dict(zip(HOPS, sizes, strict=True)),
                "reference_ratio": ratio,
                "reference_identical": identical,
                "overhead_p99_ms": pipe.percentile(99) - floor.percentile(99)
                - sum(c["p99"] for c in compute.values()),
                "overhead_p50_ms": pipe.percentile(50) - floor.percentile(50)
                - sum(c["p50"] for c in compute.values()),
                # [ms] per stage: the answer's first sight on the stage's input hop to its output hop
                "stage_ms": {"pipeline": pipe.stage_percentiles(), "floor": floor.stage_percentiles()},
                # per process per ObjectList: comparable across runs when the VM is loaded
                "cpu_ms_per_cycle": pipe.cpu_ms_per_cycle,
                "switches_per_cycle": pipe.switches_per_cycle,
                # the same for each floor relay, named as the stage it stands for
                "floor_cpu_ms_per_cycle": floor.cpu_ms_per_cycle,
                "floor_switches_per_cycle": floor.switches_per_cycle,
                "machine": stalls.summary(),
            }
            for service, peak in pipe.peak_rss.items():
                result["rss_mb"][service] = max(result["rss_mb"].get(service, 0.0), peak)
            if len(pipe.rss_samples) >= 3:
                first, last = pipe.rss_samples[1], pipe.rss_samples[-1]
                result["rss_growth"][str(n)] = {s: last[s] / first[s] - 1.0 for s in first}
    print_table(result, console)
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(result, indent=2))
    if args.plot:
        plot(result, args.plot)
    return 0


def measure_compute(n: int, cycles: int = 30) -> tuple[dict[str, dict[str, float]], float, bool]:
    """p50/p99 ms of each core on ``cycles`` consecutive frames, and the decider reference ratio.
    After the first cycles the garbage collector is settled as the services settle it
    (giveway.runtime.node.settle_gc): unsettled, a full pass over the scene's state (50-70 ms
    at 500 agents) lands inside some cycle and sets the p99."""
    bench = core_bench(n)
    scene, lanes, stop_lines, route = bench.scene, bench.lanes, bench.stop_lines, bench.route
    dp, fp, predictor = bench.decider, bench.fsm, bench.predictor
    times: dict[str, list[float]] = {"prediction": [], "decider": [], "fsm": []}
    reference_ms: list[float] = []
    identical = True
    d_state, f_state = DeciderState(), FsmState()
    threshold = gc.get_threshold()
    try:
        for k in range(cycles + 3):
            if k == 3:  # the first cycles fill caches
                settle_gc()
            stamp = k * 0.1
            objects = scene.objects(stamp)
            t0 = time.perf_counter()
            predicted = predictor.step(objects.objects, stamp)
            t1 = time.perf_counter()
            message = to_message(predicted, objects.objects, stamp=stamp, source_seq=k, map_ref=v2.MapRef.of(lanes))
            inputs = DeciderInputs(message, scene.ego(stamp), route, stop_lines, lanes)
            t2 = time.perf_counter()
            decision, next_state = decider_core.decide(inputs, d_state, dp, stamp)
            t3 = time.perf_counter()
            ego = scene.ego(stamp)
            f_inputs = FsmInputs(decision=decision_from_message(decision), ego_speed=ego.speed)
            t4 = time.perf_counter()
            f_state, _ = fsm_transition(f_state, f_inputs, fp, stamp)
            t5 = time.perf_counter()
            if k % 5 == 0:
                r0 = time.perf_counter()
                ref_decision, _ = decider_reference.decide(inputs, d_state, dp, stamp)
                reference_ms.append((time.perf_counter() - r0) * 1e3)
                identical &= _same_decision(decision, ref_decision)
            d_state = next_state
            if k >= 3:
                times["prediction"].append((t1 - t0) * 1e3)
                times["decider"].append((t3 - t2) * 1e3)
                times["fsm"].append((t5 - t4) * 1e3)
    finally:
        gc.unfreeze()
        gc.set_threshold(*threshold)
    stats = {k: {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99))} for k, v in times.items()}
    ratio = float(np.median(reference_ms) / stats["decider"]["p50"]) if reference_ms else float("nan")
    return stats, ratio, identical


def _same_decision(a, b) -> bool:
    da, db = a.decision, b.decision
    if da.kind != db.kind or getattr(da, "yield_to", None) != getattr(db, "yield_to", None):
        return False
    pairs = zip(da.agents, db.agents, strict=False)
    return len(da.agents) == len(db.agents) and all(
        (x.track_id, x.verdict) == (y.track_id, y.verdict) for x, y in pairs
    )


def print_table(result: dict, console: Console) -> None:
    table = Table(title=f"giveway end to end at {result['rate_hz']:g} Hz (ms)")
    for col in ("agents", "pred p99", "decider p99", "fsm p99", "e2e p50", "e2e p99", "e2e max",
                "floor p50", "floor p99", "overhead p99", "dropped", "ref ratio"):
        table.add_column(col, justify="right")
    for n, row in result["agents"].items():
        c = row["compute_ms"]
        table.add_row(
            n, f"{c['prediction']['p99']:.2f}", f"{c['decider']['p99']:.2f}", f"{c['fsm']['p99']:.3f}",
            f"{row['e2e_ms']['p50']:.1f}", f"{row['e2e_ms']['p99']:.1f}", f"{row['e2e_ms']['max']:.1f}",
            f"{row['floor_ms']['p50']:.1f}", f"{row['floor_ms']['p99']:.1f}", f"{row['overhead_p99_ms']:.1f}",
            f"{row['dropped']}/{row['sent']}", f"{row['reference_ratio']:.1f}x",
        )
    console.print(table)
    stages = Table(title="per stage: input hop to output hop, pipeline (floor relay) [ms]")
    stages.add_column("agents", justify="right")
    names = ("prediction", "decider", "fsm")
    for name in names:
        stages.add_column(f"{name} p50", justify="right")
        stages.add_column(f"{name} p99", justify="right")
    for n, row in result["agents"].items():
        got = row.get("stage_ms", {})
        pipe, floor = got.get("pipeline", {}), got.get("floor", {})
        cells = []
        for name in names:
            for q in ("p50", "p99"):
                p, f = pipe.get(name, {}).get(q, float("nan")), floor.get(name, {}).get(q, float("nan"))
                cells.append(f"{p:.1f} ({f:.1f})")
        stages.add_row(n, *cells)
    console.print(stages)
    for n, row in result["agents"].items():
        if "machine" in row:
            m = row["machine"]
            console.print(f"{n} agents, machine: {m['pauses_per_s']:.1f} pauses/s > 1 ms, "
                          f"{100 * m['lost_share']:.1f} % of the time lost, max {m['pause_max_ms']:.1f} ms")
    for n, row in result["agents"].items():
        cpu, switches = row.get("cpu_ms_per_cycle", {}), row.get("switches_per_cycle", {})
        console.print(f"{n} agents, per ObjectList, CPU ms (context switches): "
                      + ", ".join(f"{s} {cpu[s]:.1f} ({switches.get(s, 0):.0f})" for s in cpu))
        fcpu, fswitches = row.get("floor_cpu_ms_per_cycle", {}), row.get("floor_switches_per_cycle", {})
        if fcpu:
            console.print(f"{n} agents, per message, floor relay CPU ms (context switches): "
                          + ", ".join(f"{s} {fcpu[s]:.1f} ({fswitches.get(s, 0):.0f})" for s in fcpu))
    console.print("peak RSS [MB]: " + ", ".join(f"{s} {v:.0f}" for s, v in result["rss_mb"].items()))


def plot(result: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [int(k) for k in result["agents"]]
    rows = list(result["agents"].values())
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(n, [r["e2e_ms"]["p50"] for r in rows], "o-", label="e2e p50")
    ax.plot(n, [r["e2e_ms"]["p99"] for r in rows], "o-", label="e2e p99")
    ax.plot(n, [r["floor_ms"]["p99"] for r in rows], "s--", label="floor p99 (transport only)")
    ax.set_xlabel("agents")
    ax.set_ylabel("latency [ms]")
    ax.set_title(f"ObjectList → BehaviorState at {result['rate_hz']:g} Hz")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
