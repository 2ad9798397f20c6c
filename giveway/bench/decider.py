"""``giveway bench decider``: the vectorised core against the pure-Python reference on the
same crowded intersection (paper Figure 4's map with N agents, three modes each)."""

import argparse
import json
import time
from pathlib import Path

import numpy as np

from giveway.runtime.params import load_params
from giveway.services.yield_decider import core, reference
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.testing import decider_scenes as scenes


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--agents", default="10,50,100,200", help="comma-separated agent counts")
    parser.add_argument(
        "--repeat", type=int, default=30, help="timed cycles of the core per agent count"
    )
    parser.add_argument(
        "--reference-repeat",
        type=int,
        default=5,
        help="timed cycles of the reference per agent count",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--params", default=str(DEFAULT_PARAMS), help="decider parameter YAML")
    parser.add_argument(
        "--json", dest="json_out", default=None, metavar="OUT", help="write the results as JSON"
    )


def _times(fn, inputs, params, n: int) -> list[float]:
    # every cycle from a fresh decision state, with the memo of the latched route and map
    # kept as the node keeps it
    memo = DeciderState().memo
    fn(inputs, DeciderState(memo=memo), params, inputs.predictions.stamp)  # warm-up
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn(inputs, DeciderState(memo=memo), params, inputs.predictions.stamp)
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def _stats(ms: list[float]) -> dict[str, float]:
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "n": len(ms)}


def _same(a, b) -> bool:
    da, db = a.decision, b.decision
    if da.kind != db.kind or getattr(da, "yield_to", None) != getattr(db, "yield_to", None):
        return False
    for x, y in zip(da.agents, db.agents, strict=True):
        if (x.track_id, x.verdict, x.mode_index) != (y.track_id, y.verdict, y.mode_index):
            return False
        if (x.ttc is None) != (y.ttc is None) or (x.ttc is not None and abs(x.ttc - y.ttc) > 1e-6):
            return False
    return True


def run(args: argparse.Namespace) -> int:
    params = load_params(DeciderParams, args.params)
    counts = [int(a) for a in str(args.agents).split(",") if a.strip()]
    results: dict[str, dict] = {}
    print(
        f"{'agents':>7} {'core p50':>9} {'core p99':>9} {'ref p50':>9} {'ref p99':>9} {'ratio':>7}"
        "  decision   identical"
    )
    for n in counts:
        inputs = scenes.crowded(n, seed=args.seed + n).inputs()
        c = _times(core.decide, inputs, params, args.repeat)
        r = _times(reference.decide, inputs, params, args.reference_repeat)
        dc, _ = core.decide(inputs, DeciderState(), params, inputs.predictions.stamp)
        dr, _ = reference.decide(inputs, DeciderState(), params, inputs.predictions.stamp)
        cs, rs = _stats(c), _stats(r)
        ratio = rs["p50"] / cs["p50"]
        same = _same(dc, dr)
        results[str(n)] = {
            "core_ms": cs,
            "reference_ms": rs,
            "ratio": ratio,
            "decision": dc.decision.kind,
            "identical": same,
        }
        print(
            f"{n:>7} {cs['p50']:>9.2f} {cs['p99']:>9.2f} {rs['p50']:>9.2f} {rs['p99']:>9.2f} {ratio:>6.1f}x  "
            f"{dc.decision.kind:<10} {same}"
        )
    if args.json_out:
        Path(args.json_out).write_text(json.dumps({"agents": results}, indent=2))
        print(f"wrote {args.json_out}")
    return 0 if all(v["identical"] for v in results.values()) else 1
