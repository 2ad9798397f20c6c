"""What a recorder costs the pipeline's publishers: CPU time of a publisher process per put of
one message (default 188 KB, a 100-agent PredictedObjects v2) to 2 subscriber processes (the
decider and the bridge) and to 3 (plus a recorder), on peer links as the services have them;
alternating trials, so the machine's load changes both alike.

    python benchmarks/record_fanout.py --bytes 188484 --puts 300 --trials 4

Each subscriber is its own process that takes every sample's bytes, as the recorder does;
the measured puts start once every subscriber has received one.
"""

import argparse
import json
import os
import resource
import select
import subprocess
import sys
import time

import zenoh

from giveway.launcher.processes import free_port
from giveway.runtime.config import RuntimeConfig, zenoh_config

KEY = "giveway/ego/prediction/objects/@v2"
SUBSCRIBER = r"""
import sys, threading, zenoh
from giveway.runtime.config import RuntimeConfig, zenoh_config
session = zenoh.open(zenoh_config(RuntimeConfig(connect=[sys.argv[1]])))
got = [0]
def on_sample(sample):
    sample.payload.to_bytes()
    got[0] += 1
    if got[0] == 1:
        print("got", flush=True)
session.declare_subscriber(sys.argv[2], on_sample)
print("ready", flush=True)
threading.Event().wait()
"""


def cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _until_all_received(pub, data: bytes, subs: list[subprocess.Popen]) -> None:
    waiting = list(subs)
    while waiting:
        pub.put(data)
        ready, _, _ = select.select([p.stdout for p in waiting], [], [], 0.05)
        waiting = [p for p in waiting if not (p.stdout in ready and p.stdout.readline().strip() == "got")]


def trial(n_subs: int, size: int, puts: int, rate: float) -> float:
    """[ms] publisher CPU per put with ``n_subs`` subscriber processes."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(zenoh_config(RuntimeConfig(listen=[endpoint])))
    pub = session.declare_publisher(KEY, congestion_control=zenoh.CongestionControl.BLOCK)
    subs = [subprocess.Popen([sys.executable, "-c", SUBSCRIBER, endpoint, KEY], stdout=subprocess.PIPE, text=True)
            for _ in range(n_subs)]
    try:
        for p in subs:
            assert p.stdout.readline().strip() == "ready"
        data = os.urandom(size)
        _until_all_received(pub, data, subs)
        start = cpu_s()
        for _ in range(puts):
            pub.put(data)
            time.sleep(1.0 / rate)
        return (cpu_s() - start) / puts * 1e3
    finally:
        for p in subs:
            p.kill()
            p.wait()
        session.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bytes", type=int, default=188484)
    parser.add_argument("--puts", type=int, default=300)
    parser.add_argument("--rate", type=float, default=50.0, help="[Hz] puts per second")
    parser.add_argument("--trials", type=int, default=4)
    args = parser.parse_args()
    result: dict[int, list[float]] = {2: [], 3: []}
    for _ in range(args.trials):
        for n in result:
            result[n].append(round(trial(n, args.bytes, args.puts, args.rate), 3))
    print(json.dumps({"publisher_cpu_ms_per_put": result, "bytes": args.bytes}))


if __name__ == "__main__":
    main()
