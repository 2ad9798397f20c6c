"""CPU per message of a publisher and a subscriber process on this machine, with Zenoh's
shared-memory transport optimisation on (zenoh 1.x's default: messages above 3 KB between
peers of one host travel in shared memory), off (the services' setting,
giveway.runtime.config), and on above 256 KB only, in rotating trials.

    python benchmarks/shm_cost.py --bytes 188484,942301 --trials 4 --count 200

The subscriber takes every sample on Zenoh's receiving thread and copies it to bytes, as
the services' Node does (giveway.runtime.node); the publisher puts the payload as bytes,
as the services' Publisher does. Prints, per size and setting, the median over trials of
each process's CPU ms per message (user + system, all threads, from /proc).
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import zenoh

from giveway.bench.pipeline import ProcessWork
from giveway.runtime.config import RuntimeConfig, zenoh_config

_SUBSCRIBER = r"""
import sys, threading, zenoh, json
from giveway.runtime.config import RuntimeConfig, zenoh_config
cfg = zenoh_config(RuntimeConfig(connect=[sys.argv[1]]))
for key, value in json.loads(sys.argv[2]).items():
    cfg.insert_json5(key, json.dumps(value))
s = zenoh.open(cfg)
got = [0]
done = threading.Event()
size = int(sys.argv[3])
def on(sample):
    if len(sample.payload.to_bytes()) == size:  # not the warm-up's
        got[0] += 1
s.declare_subscriber("shm_cost/data", zenoh.handlers.Callback(on, indirect=False))
print("ready", flush=True)
sys.stdin.readline()
print(got[0], flush=True)
s.close()
"""


# what each variant sets in both processes' Zenoh config (the services' has shared memory off)
VARIANTS = {
    "shm": {"transport/shared_memory/enabled": True},  # zenoh's default: for messages above 3 KB
    "tcp": {"transport/shared_memory/enabled": False},
    "shm>256K": {
        "transport/shared_memory/enabled": True,
        "transport/shared_memory/transport_optimization/message_size_threshold": 262144,
    },
}


def trial(size: int, *, variant: str, count: int, rate: float, port: int) -> tuple[float, float, int]:
    """(publisher CPU ms, subscriber CPU ms) per message and how many arrived."""
    flag = json.dumps(VARIANTS[variant])
    endpoint = f"tcp/127.0.0.1:{port}"
    cfg = zenoh_config(RuntimeConfig(listen=[endpoint]))
    for key, value in VARIANTS[variant].items():
        cfg.insert_json5(key, json.dumps(value))
    session = zenoh.open(cfg)
    sub = subprocess.Popen([sys.executable, "-c", _SUBSCRIBER, endpoint, flag, str(size)],
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        sub.stdout.readline()
        pub = session.declare_publisher("shm_cost/data", congestion_control=zenoh.CongestionControl.BLOCK)
        payload, warm = bytes(size), bytes(size + 1)
        for _ in range(20):  # the link and, with shm, its pool set up
            pub.put(warm)
            time.sleep(0.02)
        time.sleep(0.5)
        me, them = ProcessWork(os.getpid()), ProcessWork(sub.pid)
        me0, sub0 = me.sample()[0], them.sample()
        period = 1.0 / rate
        next_at = time.perf_counter()
        for _ in range(count):
            pub.put(payload)
            next_at += period
            time.sleep(max(0.0, next_at - time.perf_counter()))
        time.sleep(0.5)
        me1, sub1 = me.sample()[0], them.sample()
        sub.stdin.write("\n")
        sub.stdin.flush()
        arrived = int(sub.stdout.readline())
        return (me1 - me0) * 1e3 / count, (sub1[0] - sub0[0]) * 1e3 / count, arrived
    finally:
        session.close()
        sub.kill()
        sub.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bytes", default="188484,942301")
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--rate", type=float, default=20.0, help="[Hz]")
    args = parser.parse_args()
    out = {}
    port = 7490
    for size in [int(b) for b in args.bytes.split(",")]:
        runs: dict[str, list[tuple[float, float, int]]] = {v: [] for v in VARIANTS}
        for k in range(args.trials):
            names = list(VARIANTS)
            for variant in names[k % len(names):] + names[: k % len(names)]:  # rotated, trial by trial
                port += 1
                runs[variant].append(trial(size, variant=variant, count=args.count, rate=args.rate, port=port))
        row = {}
        for name, rs in runs.items():
            row[name] = {
                "publisher_ms": float(np.median([r[0] for r in rs])),
                "subscriber_ms": float(np.median([r[1] for r in rs])),
                "lost": sum(args.count - r[2] for r in rs),
            }
            print(f"{size} B, {name}: publisher {row[name]['publisher_ms']:.3f} ms, subscriber "
                  f"{row[name]['subscriber_ms']:.3f} ms CPU per message (medians of {len(rs)}),"
                  f" lost {row[name]['lost']}")
        out[str(size)] = row
    print(json.dumps(out))


if __name__ == "__main__":
    main()
