"""``giveway echo``: subscribe to every v1 stream of a vehicle and print what arrives.

It decodes each sample with the schema its envelope names, so it is also a quick
way to see rejections: an undecodable sample is printed with the decoder's reason.
"""

import argparse
import json
import signal
import threading

import zenoh

from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.schemas import KeySpace, SchemaError, decode_envelope
from giveway.schemas.registry import MAJORS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", default=None, help="vehicle id (default: ego or $GIVEWAY_VEHICLE)")
    parser.add_argument("--connect", action="append", default=[], help="endpoint of a router or peer")
    parser.add_argument("--full", action="store_true", help="print whole payloads, not one-line summaries")
    parser.add_argument("--count", type=int, default=0, help="stop after this many samples (0: never)")


def run(args: argparse.Namespace) -> int:
    cfg = RuntimeConfig.from_sources(vehicle=args.vehicle, connect=args.connect)
    keys = KeySpace(cfg.vehicle)
    session = zenoh.open(zenoh_config(cfg))
    done = threading.Event()
    seen = [0]

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            env = decode_envelope(sample.payload.to_bytes())
            body = env.message.model_dump(mode="json")
            text = json.dumps(body) if args.full else _summary(body)
            print(f"{key} seq={env.seq} stamp={env.stamp:.3f} from={env.source} {text}", flush=True)
        except SchemaError as exc:
            print(f"{key} REJECTED {exc}", flush=True)
        seen[0] += 1
        if args.count and seen[0] >= args.count:
            done.set()

    for major in MAJORS:
        session.declare_subscriber(keys.all_streams(major), on_sample)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    done.wait()
    session.close()
    return 0


def _summary(body: dict) -> str:
    parts = []
    for k, v in body.items():
        if isinstance(v, list):
            parts.append(f"{k}=[{len(v)}]")
        elif isinstance(v, dict):
            parts.append(f"{k}={{{v.get('kind', '...')}}}")
        else:
            parts.append(f"{k}={v}")
    return " ".join(parts)
