"""Liveliness of a vehicle's services, for the launcher and for container health checks.

``python -m giveway.launcher.health --check NAME`` exits 0 when the liveliness token
``giveway/<vehicle>/alive/NAME`` is on the bus (a compose health check; endpoints come
from the same GIVEWAY_ZENOH_* environment as the services'). ``--watch`` prints one
JSON line per change (``{"service": ..., "alive": ...}``) until SIGTERM: the launcher
runs it next to the routers (inside a computer's namespace with --netns) and reads it.
"""

import argparse
import json
import sys

import zenoh

from giveway.runtime import Node
from giveway.runtime.cli_args import add_runtime_arguments, runtime_from_args
from giveway.runtime.config import zenoh_config
from giveway.schemas import KeySpace

WATCHER = "up_health"


def check(args: argparse.Namespace) -> int:
    runtime = runtime_from_args(args)
    key = KeySpace(runtime.vehicle).liveliness(args.check)
    with zenoh.open(zenoh_config(runtime)) as session:
        alive = any(r.ok is not None for r in session.liveliness().get(key, timeout=args.timeout))
    print(f"{args.check}: {'alive' if alive else 'not alive'}")
    return 0 if alive else 1


def watch(args: argparse.Namespace) -> int:
    node = Node(WATCHER, runtime_from_args(args))

    def on_change(service: str, alive: bool) -> None:
        if service != WATCHER:
            # one write per line: the launcher reads this file while the log shares it
            sys.stdout.write(json.dumps({"service": service, "alive": alive}) + "\n")
            sys.stdout.flush()

    node.watch_liveliness(on_change)
    node.run()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m giveway.launcher.health", description=__doc__.splitlines()[0]
    )
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--check", metavar="SERVICE", help="exit 0 if SERVICE's liveliness token is present"
    )
    what.add_argument("--watch", action="store_true", help="print liveliness changes as JSON lines")
    parser.add_argument(
        "--timeout", type=float, default=3.0, help="[s] to wait for an answer with --check"
    )
    add_runtime_arguments(parser)
    args = parser.parse_args(argv)
    return check(args) if args.check else watch(args)


if __name__ == "__main__":
    sys.exit(main())
