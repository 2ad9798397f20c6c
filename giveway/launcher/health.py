"""Liveliness of a vehicle's services, for the launcher and for container health checks.

``python -m giveway.launcher.health --check NAME`` exits 0 when the liveliness token
``giveway/<vehicle>/alive/NAME`` is on the bus (a compose health check; endpoints come
from the same GIVEWAY_ZENOH_* environment as the services'). ``--watch`` prints one
JSON line per change until SIGTERM: ``{"service": ..., "alive": ...}`` when a liveliness
token comes or goes, ``{"service": ..., "diagnostics": false, "silent_s": ...}`` when a
service's Diagnostics (1 Hz) stopped for ``--silent-after`` seconds and
``{"service": ..., "diagnostics": true}`` when they come (again). The launcher runs it
next to the routers (inside a computer's namespace with --netns), reads it, and restarts
a process that still exists but went silent (frozen). It reads liveliness and
Diagnostics, nothing else (its certificate allows no more: giveway.launcher.security).
"""

import argparse
import json
import sys
import threading
import time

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


class Silence:
    """When each service's Diagnostics last came (monotonic clock), and which are silent."""

    def __init__(self, limit: float) -> None:
        self.limit = limit
        self.heard: dict[str, float] = {}
        self.silent: set[str] = set()

    def heard_from(self, service: str, now: float) -> bool:
        """Record one; True if the service is heard for the first time or after a silence."""
        new = service not in self.heard or service in self.silent
        self.heard[service] = now
        self.silent.discard(service)
        return new

    def gone_silent(self, now: float) -> list[tuple[str, float]]:
        """Services silent for ``limit`` since the last check: (name, seconds since heard)."""
        found = [(s, now - t) for s, t in self.heard.items() if s not in self.silent and now - t > self.limit]
        self.silent.update(s for s, _ in found)
        return found


def watch(args: argparse.Namespace) -> int:
    node = Node(WATCHER, runtime_from_args(args))
    out = threading.Lock()
    silence = Silence(args.silent_after)

    def say(line: dict) -> None:
        # one write per line: the launcher reads this file while the log shares it
        with out:
            sys.stdout.write(json.dumps(line) + "\n")
            sys.stdout.flush()

    def on_change(service: str, alive: bool) -> None:
        if service != WATCHER:
            say({"service": service, "alive": alive})

    def on_diagnostics(msg, _env) -> None:
        if msg.service != WATCHER and silence.heard_from(msg.service, time.monotonic()):
            say({"service": msg.service, "diagnostics": True})

    def check() -> None:
        for service, silent_s in silence.gone_silent(time.monotonic()):
            say({"service": service, "diagnostics": False, "silent_s": round(silent_s, 3)})

    node.watch_liveliness(on_change)
    node.subscribe_diagnostics(on_diagnostics)
    node.every(min(0.25, args.silent_after / 4), check)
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
    parser.add_argument(
        "--silent-after",
        type=float,
        default=5.0,
        help="[s] without a service's Diagnostics before --watch reports it silent",
    )
    add_runtime_arguments(parser)
    args = parser.parse_args(argv)
    return check(args) if args.check else watch(args)


if __name__ == "__main__":
    sys.exit(main())
