"""``giveway`` command line: one subcommand per job, each implemented in its own module.

Modules are imported only when their subcommand runs, so ``giveway --help`` stays
fast and a broken optional dependency cannot break unrelated commands. Each module
exposes ``add_arguments(parser)`` and ``run(args) -> int``.
"""

import argparse
import importlib
import sys

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("giveway.sim.demo", "closed-loop demo: router, four services and SUMO on the default roundabout"),
    "eval": ("giveway.sim.eval", "run a scenario suite or your own SUMO network and judge every episode"),
    "tune": (
        "giveway.sim.tune",
        "search the decider's and FSM's parameters with Optuna on generated-train, write them as YAML",
    ),
    "scenario": (
        "giveway.sim.scenario_cli",
        "list a suite's scenarios, show one generated give-way area (drawn parameters, PNG)",
    ),
    "replay": ("giveway.replay.cli", "drive recorded traffic on a Lanelet2 map through the services and judge it"),
    "bridge": ("giveway.sim.bridge_cli", "the SUMO bridge process (ego state, route, objects <-> behaviour)"),
    "map": ("giveway.services.map.cli", "map service: serve a Lanelet2/SUMO/YAML map, inspect a map, route"),
    "prediction": ("giveway.services.prediction.cli", "prediction service: particle-filter multi-modal trajectories"),
    "decider": ("giveway.services.yield_decider.cli", "yield decider service: VOI filters and TTC check"),
    "fsm": ("giveway.services.fsm.cli", "behaviour state machine service (YieldStop / YieldWait ...)"),
    "router": ("giveway.runtime.router", "a Zenoh router (Python session in router mode)"),
    "echo": ("giveway.tools.echo", "print every v1 message of a vehicle, decoded (a recorder)"),
    "record": ("giveway.record.cli", "record every stream of a vehicle into an MCAP file"),
    "play": ("giveway.record.play_cli", "play a recording's input streams back onto the bus, compare the answers"),
    "up": ("giveway.launcher.cli", "start a placement's routers and services as supervised processes"),
    "down": ("giveway.launcher.instance", "stop a placement started by `giveway up` and remove what it left"),
    "bench": ("giveway.bench.cli", "benchmarks: per-stage compute, end-to-end latency and its floor"),
}


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="giveway", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = next((a for a in argv if not a.startswith("-")), None)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == wanted:
            mod = importlib.import_module(module)
            mod.add_arguments(p)
            p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in COMMANDS:
        # A command that parses its own arguments (e.g. `bench`, which picks a benchmark first).
        mod = importlib.import_module(COMMANDS[argv[0]][0])
        if hasattr(mod, "main_argv"):
            return int(mod.main_argv(argv[1:]) or 0)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0 if not argv else 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return 130


def _version() -> str:
    from giveway import __version__

    return f"giveway {__version__}"


if __name__ == "__main__":
    sys.exit(main())
