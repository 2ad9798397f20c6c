"""``giveway decider serve [--params FILE] [--set k=v] [zenoh flags]``."""

import argparse
import sys

from giveway.runtime.cli_args import add_params_arguments, add_runtime_arguments, runtime_from_args
from giveway.runtime.params import ParamsError, load_params
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    serve = sub.add_parser("serve", help="run the yield decider node until SIGINT/SIGTERM")
    add_params_arguments(serve, str(DEFAULT_PARAMS))
    add_runtime_arguments(serve)
    show = sub.add_parser("params", help="print the validated parameters as YAML")
    add_params_arguments(show, str(DEFAULT_PARAMS))


def run(args: argparse.Namespace) -> int:
    try:
        params = load_params(DeciderParams, args.params, args.overrides)
    except ParamsError as exc:
        print(f"giveway decider: {exc}", file=sys.stderr)
        return 2
    if args.action == "params":
        import yaml

        print(yaml.safe_dump(params.model_dump(mode="json"), sort_keys=False), end="")
        return 0
    from giveway.services.yield_decider.node import DeciderNode

    DeciderNode(params, runtime_from_args(args)).run()
    return 0
