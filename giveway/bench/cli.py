"""``giveway bench [WHAT] [options]``: ``e2e`` (default), ``prediction`` or ``decider``."""

import argparse
import importlib

BENCHES = {
    "e2e": ("giveway.bench.e2e", "end-to-end latency over real Zenoh, its floor, compute per stage, RSS"),
    "prediction": ("giveway.bench.prediction", "prediction core vs the per-particle reference loop"),
    "decider": ("giveway.bench.decider", "yield decider core vs the pure-Python reference"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # Only for `giveway --help`; `main_argv` parses the real arguments.
    parser.add_argument("what", nargs="?", choices=sorted(BENCHES), default="e2e")


def run(args: argparse.Namespace) -> int:
    return main_argv([args.what])


def main_argv(argv: list[str]) -> int:
    rest = list(argv)
    what = rest.pop(0) if rest and rest[0] in BENCHES else "e2e"
    module, help_text = BENCHES[what]
    mod = importlib.import_module(module)
    parser = argparse.ArgumentParser(
        prog=f"giveway bench {what}",
        description=f"{help_text}. Other benchmarks: "
        + ", ".join(f"`giveway bench {k}`" for k in BENCHES if k != what),
    )
    mod.add_arguments(parser)
    return int(mod.run(parser.parse_args(rest)) or 0)
