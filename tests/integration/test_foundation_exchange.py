"""Two real processes exchange every stream over Zenoh on loopback; late joiners get the map."""

import sys
import threading
from pathlib import Path

import zenoh
from conftest import wait_until

from giveway.runtime import Node, RuntimeConfig, zenoh_config
from giveway.schemas import STREAMS
from giveway.schemas.samples import samples

PEER = Path(__file__).parent / "peers" / "publish_samples.py"


class Inbox:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.by_path: dict[str, list] = {}

    def handler(self, path, ignore: str | None = None):
        """Records ``path``'s messages, except those from source ``ignore``."""

        def on_message(message, envelope):
            if envelope.source == ignore:
                return
            with self.lock:
                self.by_path.setdefault(path, []).append((message, envelope))

        return on_message

    def paths(self) -> set[str]:
        with self.lock:
            return set(self.by_path)


def _subscribe_all(node: Node, inbox: Inbox) -> None:
    for path in STREAMS:
        if path == "diagnostics":
            # the node's own Diagnostics come in too, before the peer's if it starts slowly
            node.subscribe_diagnostics(inbox.handler(path, ignore=node.service))
        else:
            node.subscribe(path, inbox.handler(path))


def test_every_stream_crosses_processes_and_late_joiners_get_latched_maps(processes, router):
    alive: list[tuple[str, bool]] = []
    watcher = Node("watcher", RuntimeConfig(connect=[router]))
    watcher.watch_liveliness(lambda service, up: alive.append((service, up)))

    early = Inbox()
    _subscribe_all(watcher, early)
    peer = processes.start([sys.executable, str(PEER), router], name="peer")

    try:
        assert wait_until(lambda: early.paths() == set(STREAMS), timeout=20), f"got only {early.paths()}"
        expected = samples()
        for path, received in early.by_path.items():
            message, envelope = received[0]
            assert envelope.source == "sample_publisher"
            if path != "diagnostics":
                assert message == expected[STREAMS[path].schema], path
        assert ("sample_publisher", True) in alive

        # A subscriber that joins long after the one-off publication still gets the latched
        # streams: after ten more of the peer's periodic samples.
        with early.lock:
            before = len(early.by_path["ego/state"])
        assert wait_until(lambda: len(early.by_path["ego/state"]) >= before + 10, timeout=10)
        late_node = Node("late_joiner", RuntimeConfig(connect=[router]))
        late = Inbox()
        for path, stream in STREAMS.items():
            if stream.latched:
                late_node.subscribe(path, late.handler(path))
        latched = {p for p, s in STREAMS.items() if s.latched}
        assert wait_until(lambda: late.paths() == latched, timeout=10), f"late joiner got {late.paths()}"
        assert late.by_path["map/lanes"][0][0] == expected["MapLanes"]
        late_node.close()

        # Liveliness: the service disappears when its process ends.
        peer.terminate()
        peer.wait(timeout=10)
        assert wait_until(lambda: ("sample_publisher", False) in alive, timeout=10)
    finally:
        watcher.close()


def test_a_subscriber_rejects_garbage_and_keeps_receiving(processes, router):
    node = Node("consumer", RuntimeConfig(connect=[router]))
    inbox = Inbox()
    node.subscribe("ego/state", inbox.handler("ego/state"))
    processes.start([sys.executable, str(PEER), router], name="peer")
    raw = zenoh.open(zenoh_config(RuntimeConfig(connect=[router])))
    try:
        assert wait_until(lambda: "ego/state" in inbox.paths(), timeout=20)
        raw.put(node.keys.stream("ego/state"), b"\x93garbage")
        assert wait_until(lambda: node.diagnostics.counter("rejected/ego/state") >= 1, timeout=5)
        before = len(inbox.by_path["ego/state"])
        assert wait_until(lambda: len(inbox.by_path["ego/state"]) > before + 3, timeout=5)
        reasons = [r.reason for r in node.diagnostics.snapshot(0.0).rejections]
        assert any("msgpack" in r or "<envelope>" in r for r in reasons), reasons
    finally:
        raw.close()
        node.close()
