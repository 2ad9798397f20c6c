"""``giveway up`` and its flags: a placement's routers and services as supervised processes
(giveway.launcher.launch), its compose file (``--print-compose``) or its scenario alone
(``--prepare-scenario``). ``giveway down`` removes what a crashed launch left
(giveway.launcher.instance).
"""

import argparse
import sys
from pathlib import Path

from giveway.launcher import instance
from giveway.launcher.compose import compose_yaml
from giveway.launcher.launch import DEFAULT_PLACEMENT, Launch
from giveway.launcher.netns import NetnsError
from giveway.launcher.placement import (
    PlacementError,
    load_placement,
)
from giveway.runtime.log import Logger


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--placement",
        default=str(DEFAULT_PLACEMENT),
        help="placement YAML (default: single computer)",
    )
    parser.add_argument(
        "--netns", action="store_true", help="one network namespace per computer (needs root)"
    )
    parser.add_argument(
        "--name",
        default="",
        help="to run one placement more than once at a time: a name for this launch (give it to"
        " `giveway down` too)",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=0,
        help="run this many closed-loop episodes, then stop (0: run until Ctrl-C)",
    )
    parser.add_argument(
        "--scenario", default="roundabout", help="scenario of the episodes (default roundabout)"
    )
    parser.add_argument(
        "--seed", type=int, default=1, help="base seed (the bridge runs episode seed*1000+k)"
    )
    parser.add_argument(
        "--clock", choices=["lockstep", "realtime"], default="lockstep", help="bridge clock"
    )
    parser.add_argument("--json", dest="json_out", help="write the episodes' verdicts here")
    parser.add_argument(
        "--logdir", help="one log file per process (default: a new temporary folder)"
    )
    parser.add_argument(
        "--state",
        help="keep a JSON file with pids, endpoints and namespaces up to date (for tests)",
    )
    parser.add_argument(
        "--ready-timeout", type=float, default=60.0, help="[s] for every service to come alive"
    )
    parser.add_argument("--episode-timeout", type=float, default=600.0, help="[s] for one episode")
    parser.add_argument(
        "--unresponsive-after",
        type=float,
        default=5.0,
        help="[s] a running service's Diagnostics (1 Hz) or liveliness token may be missing before"
        " it is taken as frozen and restarted",
    )
    parser.add_argument(
        "--secure",
        action="store_true",
        help="mutual TLS between all processes and access control in the routers "
        "(test certificates are made under the log folder)",
    )
    parser.add_argument(
        "--print-compose",
        action="store_true",
        help="print the placement as a compose file and exit",
    )
    parser.add_argument(
        "--computer", help="with --print-compose: only this computer (host networking)"
    )
    parser.add_argument(
        "--zenohd",
        action="store_true",
        help="with --print-compose: routers from the eclipse/zenoh image (needs a registry)",
    )
    parser.add_argument(
        "--prepare-scenario", metavar="DIR", help="build the scenario's network into DIR and exit"
    )


def run(args: argparse.Namespace) -> int:
    log = Logger("up")
    try:
        placement = load_placement(args.placement)
    except PlacementError as exc:
        log.error("bad_placement", error=str(exc))
        return 2
    if args.print_compose:
        sys.stdout.write(
            compose_yaml(placement, Path(args.placement).name, args.computer, zenohd=args.zenohd)
        )
        return 0
    from giveway.launcher.scenario import ScenarioError, prepare

    if args.prepare_scenario:
        try:
            net = prepare(args.prepare_scenario, args.scenario, args.seed)
        except ScenarioError as exc:
            log.error("scenario_failed", error=str(exc))
            return 2
        log.info("scenario_ready", net=str(net))
        return 0
    try:
        return Launch(placement, args, log).run()
    except NetnsError as exc:
        log.error("netns_failed", error=str(exc))
        return 2
    except ScenarioError as exc:
        log.error("scenario_failed", error=str(exc))
        return 2
    except instance.AlreadyRunning as exc:
        log.error("already_running", error=str(exc))
        return 2
