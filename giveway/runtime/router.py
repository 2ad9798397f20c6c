"""``giveway router``: a Zenoh router in Python.

No ``zenohd`` binary comes from the package registries; a session opened in
router mode routes for every peer and client that connects to it. The compose file's
routers run it from the project's image; where a registry is reachable the official
``eclipse/zenoh`` image does the same job (``giveway up --print-compose --zenohd``).
"""

import argparse
import threading

import zenoh

from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.runtime.log import Logger
from giveway.runtime.shutdown import install as stop_on_signals


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--listen", action="append", default=[], help="endpoint, e.g. tcp/0.0.0.0:7447 (repeatable)")
    parser.add_argument("--connect", action="append", default=[], help="another router to connect to (repeatable)")
    parser.add_argument("--zenoh", dest="zenoh_file", help="Zenoh config file (JSON5 or YAML)")


def run(args: argparse.Namespace) -> int:
    cfg = RuntimeConfig.from_sources(
        mode="router", listen=args.listen, connect=args.connect, zenoh_file=args.zenoh_file
    )
    log = Logger("router")
    session = zenoh.open(zenoh_config(cfg))
    stop = threading.Event()
    stop_on_signals(stop, on_force=lambda code: log.warning("router_close_timed_out", exit=code))
    log.info(
        "router_up",
        zid=str(session.info.zid()),
        listen=",".join(cfg.listen) or "default",
        connect=",".join(cfg.connect),
    )
    stop.wait()
    session.close()
    log.info("router_down")
    return 0
