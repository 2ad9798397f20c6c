"""``giveway prediction serve``: the prediction node."""

import argparse

from giveway.runtime.cli_args import add_params_arguments, add_runtime_arguments, runtime_from_args
from giveway.runtime.params import ParamsError, load_params
from giveway.services.prediction.params import DEFAULT_PARAMS, PredictionParams


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION")
    serve = sub.add_parser("serve", help="subscribe map and objects, publish prediction/objects")
    add_params_arguments(serve, str(DEFAULT_PARAMS))
    add_runtime_arguments(serve)


def run(args: argparse.Namespace) -> int:
    if args.action != "serve":
        print("usage: giveway prediction serve [--params FILE] [--set k=v] [zenoh flags]")
        return 2
    try:
        params = load_params(PredictionParams, args.params, args.overrides)
    except ParamsError as exc:
        print(f"giveway prediction: {exc}")
        return 2
    from giveway.services.prediction.node import PredictionNode

    PredictionNode(params, runtime_from_args(args)).run()
    return 0
