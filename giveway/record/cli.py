"""``giveway record``: every stream of a vehicle into an MCAP file, until Ctrl-C, SIGTERM or
``--duration`` or ``--count`` messages. Exit 1 when anything was dropped or rejected (the file is still complete
up to that)."""

import argparse
import signal
import threading

from giveway.record.recorder import Recorder
from giveway.runtime.config import RuntimeConfig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", default=None, help="vehicle id (default: ego or $GIVEWAY_VEHICLE)")
    parser.add_argument("--connect", action="append", default=[], help="endpoint of a router or peer")
    parser.add_argument("--out", default="giveway.mcap", help="MCAP file to write (default ./giveway.mcap)")
    parser.add_argument("--duration", type=float, default=0.0, help="[s] wall time to record (0: until stopped)")
    parser.add_argument("--foxglove", action=argparse.BooleanOptionalAction, default=True,
                        help="also write the viewer channels (/giveway/<vehicle>/viz/...; default on)")
    parser.add_argument("--count", type=int, default=0, help="stop after this many messages (0: never)")
    parser.add_argument(
        "--queue-mb", type=float, default=512.0,
        help="[MiB] messages waiting to be written; beyond it they are dropped and counted",
    )


def run(args: argparse.Namespace) -> int:
    cfg = RuntimeConfig.from_sources(vehicle=args.vehicle, connect=args.connect)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    recorder = Recorder(args.out, cfg, max_queue_bytes=int(args.queue_mb * (1 << 20)), foxglove=args.foxglove)
    ready = recorder.wait_ready()
    print(f"recording giveway/{cfg.vehicle}/** to {args.out}" + ("" if ready else " (no probe came back yet)"),
          flush=True)
    if args.count > 0:
        threading.Thread(
            target=lambda: recorder.wait_received(args.count, None) and done.set(), daemon=True
        ).start()
    done.wait(args.duration if args.duration > 0 else None)
    summary = recorder.close()
    print("\n".join(summary.lines()), flush=True)
    return 1 if summary.dropped or summary.rejected else 0
