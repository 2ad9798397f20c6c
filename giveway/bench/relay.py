"""A relay process of the transport floor: receive on one key, publish a payload of
a given size on the next, doing no other work. ``python -m giveway.bench.relay``."""

import argparse
import signal
import struct
import threading

import zenoh

from giveway.runtime.config import RuntimeConfig, zenoh_config


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--sub", required=True)
    parser.add_argument("--pub", required=True)
    parser.add_argument("--size", type=int, required=True, help="[bytes] of the payload published")
    args = parser.parse_args()
    session = zenoh.open(zenoh_config(RuntimeConfig(connect=[args.connect])))
    # as the pipeline publishes (giveway.runtime.Publisher): block, never drop
    publisher = session.declare_publisher(args.pub, congestion_control=zenoh.CongestionControl.BLOCK)
    filler = bytes(max(args.size - 8, 0))

    def on_sample(sample: zenoh.Sample) -> None:
        # The first 8 bytes carry the probe id through the chain.
        probe = sample.payload.to_bytes()[:8]
        publisher.put(probe + filler)

    # on Zenoh's receiving thread, as the services' Node subscribes
    session.declare_subscriber(args.sub, zenoh.handlers.Callback(on_sample, indirect=False))
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    print("relay ready", flush=True)
    done.wait()
    session.close()


def probe_id(payload: bytes) -> int:
    return int(struct.unpack("<q", payload[:8])[0])


if __name__ == "__main__":
    main()
