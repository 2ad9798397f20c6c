"""``giveway bench [WHAT]``: ``prediction``, ``decider`` or (default) ``e2e``."""

import argparse
import importlib
import sys

BENCHES = {
    "e2e": ("giveway.bench.e2e", "end-to-end latency over real Zenoh, its floor, compute per stage, RSS"),
    "prediction": ("giveway.bench.prediction", "prediction core vs the per-particle reference loop"),
    "decider": ("giveway.bench.decider", "yield decider core vs the pure-Python reference"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bench", metavar="WHAT")
    argv = sys.argv[sys.argv.index("bench") + 1 :] if "bench" in sys.argv else []
    wanted = next((a for a in argv if not a.startswith("-")), "e2e")
    for name, (module, help_text) in BENCHES.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == wanted:
            mod = importlib.import_module(module)
            mod.add_arguments(p)
            p.set_defaults(_bench_run=mod.run)
    if wanted == "e2e" and (not argv or argv[0].startswith("-")):
        # `giveway bench --agents ...` is the e2e benchmark
        mod = importlib.import_module(BENCHES["e2e"][0])
        mod.add_arguments(parser)
        parser.set_defaults(_bench_run=mod.run)


def run(args: argparse.Namespace) -> int:
    return int(args._bench_run(args) or 0)
