"""What a recorder costs the pipeline at 100 agents, end to end: `giveway bench` runs in
alternating pairs, without and with `--record`, each in a process of its own; per run the
CPU per ObjectList of the pipeline's processes (router, prediction, decider, FSM) and of the
recorder, and the machine's pauses. The ratio of the pairs' medians is the figure; read it
beside the pauses (a loaded or pausing VM moves single runs by tens of percent).

    python benchmarks/record_cost.py --pairs 5 --seconds 20 [--agents 100] [--no-foxglove]
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

PIPELINE = ("router", "prediction", "decider", "fsm")


def one(agents: int, seconds: float, record: Path | None, foxglove: bool, out: Path) -> dict:
    argv = [sys.executable, "-m", "giveway.cli", "bench", "--agents", str(agents), "--seconds", str(seconds),
            "--json", str(out)]
    if record is not None:
        argv += ["--record", str(record)] + ([] if foxglove else ["--no-foxglove"])
    subprocess.run(argv, check=True, capture_output=True, text=True)
    row = json.loads(out.read_text())["agents"][str(agents)]
    cpu = row["cpu_ms_per_cycle"]
    return {
        "pipeline_ms": sum(cpu.get(s, 0.0) for s in PIPELINE),
        "recorder_ms": cpu.get("recorder", 0.0),
        "pauses_per_s": row["machine"]["pauses_per_s"],
        "lost_pct": round(100.0 * row["machine"]["lost_share"], 1),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pairs", type=int, default=5)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--agents", type=int, default=100)
    p.add_argument("--no-foxglove", action="store_true")
    args = p.parse_args()
    runs: dict[str, list[dict]] = {"without": [], "with": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.pairs):
            for kind in ("without", "with") if k % 2 == 0 else ("with", "without"):
                rec = Path(tmp) / f"rec{k}" if kind == "with" else None
                r = one(args.agents, args.seconds, rec, not args.no_foxglove, Path(tmp) / f"{kind}{k}.json")
                runs[kind].append(r)
                print(f"pair {k} {kind:7s} pipeline {r['pipeline_ms']:.1f} ms, recorder {r['recorder_ms']:.1f} ms "
                      f"per ObjectList; machine {r['pauses_per_s']:.1f} pauses/s, {r['lost_pct']} % lost", flush=True)
    med = {kind: statistics.median(r["pipeline_ms"] for r in rows) for kind, rows in runs.items()}
    rec = statistics.median(r["recorder_ms"] for r in runs["with"])
    print(json.dumps({
        "pipeline_cpu_ms_per_objectlist": {k: round(v, 2) for k, v in med.items()},
        "ratio_with_over_without": round(med["with"] / med["without"], 3),
        "recorder_cpu_ms_per_objectlist": round(rec, 2),
        "runs": runs,
    }, indent=2))


if __name__ == "__main__":
    main()
