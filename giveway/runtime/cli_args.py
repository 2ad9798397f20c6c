"""Command-line flags every service shares: how to reach Zenoh, which parameters."""

import argparse

from giveway.runtime.config import RuntimeConfig


def add_runtime_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("zenoh")
    g.add_argument("--vehicle", default=None, help="vehicle id in every key (default ego, or $GIVEWAY_VEHICLE)")
    g.add_argument("--mode", choices=["peer", "client"], default=None, help="Zenoh session mode (default peer)")
    g.add_argument("--connect", action="append", default=[], help="endpoint to connect to, e.g. tcp/127.0.0.1:7447")
    g.add_argument("--listen", action="append", default=[], help="endpoint to listen on")
    g.add_argument("--zenoh", dest="zenoh_file", default=None, help="Zenoh config file (JSON5 or YAML)")


def add_params_arguments(parser: argparse.ArgumentParser, default_path: str) -> None:
    """``--params FILE`` merged over the defaults in ``default_path``, then ``--set`` overrides."""
    parser.add_argument("--params", default=None, metavar="FILE",
                        help=f"parameter YAML merged over the defaults ({default_path})")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override one parameter (repeatable; vehicle.KEY for ego's capabilities)")


def runtime_from_args(args: argparse.Namespace) -> RuntimeConfig:
    return RuntimeConfig.from_sources(
        vehicle=args.vehicle, mode=args.mode, connect=args.connect, listen=args.listen, zenoh_file=args.zenoh_file
    )
