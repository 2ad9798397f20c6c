"""A sender that comes and goes leaves no memory behind in its receivers.

The evaluation starts a map service per map, and the prediction, the decider and the router
outlive them all. With Zenoh's shared memory, a message of 3 KB or more went through a
16 MiB pool of its sender's, and each receiver kept every sender's pool mapped for its own
lifetime, after the sender had gone (eclipse-zenoh/zenoh#2787): 17 MB more per map in each.
"""

import sys
from pathlib import Path

import pytest
import zenoh
from conftest import wait_until

from giveway.runtime import RuntimeConfig, zenoh_config

KEY = "giveway/test/large"
# puts a map-sized payload every 50 ms until stopped, through the services' Zenoh config
SENDER = f"""
import sys, time, zenoh
from giveway.runtime import RuntimeConfig, zenoh_config
with zenoh.open(zenoh_config(RuntimeConfig(connect=[sys.argv[1]]))) as session:
    while True:
        session.put({KEY!r}, bytes(256 * 1024))
        time.sleep(0.05)
"""


def _shared_mappings() -> set[str]:
    lines = Path("/proc/self/maps").read_text().splitlines()
    return {line.split()[-1] for line in lines if line.endswith(".zenoh")}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_senders_that_have_gone_leave_nothing_mapped_in_a_receiver(processes, router):
    received: list[int] = []

    def on_sample(sample: zenoh.Sample) -> None:
        received.append(len(sample.payload.to_bytes()))

    with zenoh.open(zenoh_config(RuntimeConfig(connect=[router]))) as session:
        sub = session.declare_subscriber(KEY, on_sample)
        before = _shared_mappings()
        for generation in range(3):
            received.clear()
            sender = processes.start([sys.executable, "-c", SENDER, router], name=f"sender{generation}")
            # a few: the first ones may come before the sessions have settled on a link
            assert wait_until(lambda: len(received) >= 20, timeout=20), processes.log_of(sender)
            sender.terminate()
            sender.wait(timeout=10)
        assert _shared_mappings() - before == set(), "shared memory of senders that have gone is still mapped"
        sub.undeclare()
