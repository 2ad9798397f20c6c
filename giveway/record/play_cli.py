"""``giveway play FILE.mcap``: put a recording's input streams back on the bus; with
``--compare``, match the services' new answers with the recorded ones.

Exit 0: played (and, with --compare, no differences); 1: differences; 2: the recording or
the pipeline failed (no answer at all, an unknown stream).
"""

import argparse
import json
from pathlib import Path

from giveway.record.compare import Answer, compare, settled_from
from giveway.record.play import OUTPUTS, Player
from giveway.record.reader import Recorded, read
from giveway.runtime.config import RuntimeConfig
from giveway.schemas.registry import STREAM_VERSIONS
from giveway.sim import params as sim_params

DEFAULT_STREAMS = "perception/objects,ego/state,ego/route"
RESTART_GAP = 5.0  # [s] the decider's and the FSM's restart_gap default


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="an MCAP recording (giveway record, --record FILE.mcap)")
    parser.add_argument("--streams", default=DEFAULT_STREAMS,
                        help=f"comma-separated stream paths to put back (default {DEFAULT_STREAMS})")
    clock = parser.add_mutually_exclusive_group()
    clock.add_argument("--rate", type=float, default=1.0, help="speed factor of the recorded timing (default 1.0)")
    clock.add_argument("--lockstep", action="store_true",
                       help="each recorded ObjectList is a step: wait for the FSM's answer before the next")
    parser.add_argument("--compare", action="store_true", help="match the new answers with the recorded ones")
    parser.add_argument("--json", metavar="OUT", help="write the comparison as JSON here")
    parser.add_argument("--since", type=float, default=None,
                        help="[s] compare from this source stamp (default: after the recorded warm-up's restart jump)")
    parser.add_argument("--t0", type=float, default=60.0,
                        help="[s] subtracted from stamps in printed times (default 60: a demo's simulation time)")
    parser.add_argument("--startup-timeout", type=float, default=None,
                        help="[s] wall time for the services' first usable answer (default: sim.yaml's "
                        "bridge.startup_timeout, 60)")
    parser.add_argument("--vehicle", default=None, help="vehicle id (default: ego or $GIVEWAY_VEHICLE)")
    parser.add_argument("--connect", action="append", default=[], help="endpoint of a router or peer")


def recorded_answers(file: Path) -> list[Answer]:
    """The recording's decisions and behaviour states that name their source."""
    out = []
    for rec in read(file, OUTPUTS):
        msg = rec.envelope.message
        if getattr(msg, "source_stamp", None) is not None:
            out.append(Answer(rec.stream.path, msg.source_stamp, msg.source_seq, msg.model_dump(mode="json")))
    return out


def _inputs(file: Path, streams: str) -> list[Recorded]:
    paths = [p.strip() for p in streams.split(",") if p.strip()]
    unknown = [p for p in paths if p not in STREAM_VERSIONS]
    if unknown:
        raise ValueError(f"unknown streams {unknown}; known: {sorted(STREAM_VERSIONS)}")
    messages = read(file, paths)
    if not messages:
        raise ValueError(f"{file} holds no message of {', '.join(paths)}")
    return messages


def run(args: argparse.Namespace) -> int:
    file = Path(args.file)
    try:
        messages = _inputs(file, args.streams)
    except (OSError, ValueError) as exc:
        print(f"giveway play: {exc}", flush=True)
        return 2
    cfg = RuntimeConfig.from_sources(vehicle=args.vehicle, connect=args.connect)
    bridge = sim_params.load().bridge
    if args.startup_timeout is not None:
        bridge = bridge.model_copy(update={"startup_timeout": args.startup_timeout})
    player = Player(cfg, bridge)
    steps = {r.envelope.stamp for r in messages if r.stream.path == "perception/objects"}
    since = args.since if args.since is not None else settled_from(steps, RESTART_GAP)
    try:
        if args.lockstep:
            player.play_lockstep(messages, since)
            steps = {s for s in steps if s >= since}
        else:
            player.play_at_rate(messages, args.rate)
        player.settle(steps, bridge.lockstep_timeout)
    except (RuntimeError, ValueError) as exc:
        print(f"giveway play: {exc}", flush=True)
        return 2
    finally:
        player.close()
    res = player.result
    print(f"played {res.steps} steps ({res.unanswered} unanswered): "
          + ", ".join(f"{p} {n}" for p, n in sorted(res.published.items())), flush=True)
    if not args.compare:
        return 0
    report = compare(recorded_answers(file), res.answers, since=since, t0=args.t0)
    report["since"] = since
    for item in report["items"]:
        print(item["text"], flush=True)
    print(f"compared {report['compared']} recorded answers from source stamp {since:.1f}: "
          f"{report['differences']} differences", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    return 1 if report["differences"] else 0
