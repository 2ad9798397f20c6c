"""``giveway fsm serve``: run the behaviour state machine node."""

import argparse
import sys

from giveway.runtime.cli_args import add_params_arguments, add_runtime_arguments, runtime_from_args
from giveway.runtime.params import ParamsError, load_params
from giveway.services.fsm.params import DEFAULT_PARAMS, FsmParams


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    serve = sub.add_parser(
        "serve", help="subscribe decision/yield and ego/state, publish behavior/state"
    )
    add_params_arguments(serve, str(DEFAULT_PARAMS))
    add_runtime_arguments(serve)


def run(args: argparse.Namespace) -> int:
    try:
        params = load_params(FsmParams, args.params, args.overrides)
    except ParamsError as exc:
        print(f"giveway fsm: {exc}", file=sys.stderr)
        return 2
    from giveway.services.fsm.node import FsmNode

    FsmNode(params, runtime_from_args(args)).run()
    return 0
