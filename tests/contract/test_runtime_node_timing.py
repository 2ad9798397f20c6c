"""Node over real Zenoh: with debug logs each sample says where its time went, and
``settle`` exempts long-lived state from the garbage collector without exempting garbage."""

import gc
import io
import threading
import weakref

import pytest
from conftest import wait_until

from giveway.runtime import Node, RuntimeConfig
from giveway.runtime.log import Logger
from giveway.runtime.node import GC_YOUNG_THRESHOLD
from giveway.schemas import decode_envelope
from giveway.schemas.v1 import Dimensions, EgoState, Pose


class _Lines(io.StringIO):
    def __init__(self) -> None:
        super().__init__()
        self.lock = threading.Lock()

    def write(self, s: str) -> int:
        with self.lock:
            return super().write(s)

    def lines(self, event: str) -> list[dict[str, str]]:
        with self.lock:
            text = self.getvalue()
        found = []
        for line in text.splitlines():
            if f" DEBUG   {event} " in line:
                found.append(dict(kv.split("=", 1) for kv in line.split(f" {event} ", 1)[1].split()))
        return found


def _ego(stamp: float) -> EgoState:
    return EgoState(stamp=stamp, pose=Pose(x=0.0, y=0.0, yaw=0.0), speed=1.0,
                    dimensions=Dimensions(length=4.8, width=1.9))


@pytest.mark.parametrize("latest_only", [False, True])
def test_debug_logs_time_decoding_waiting_handling_and_publishing(router, monkeypatch, latest_only):
    monkeypatch.setenv("GIVEWAY_LOG_LEVEL", "debug")
    monkeypatch.setenv("GIVEWAY_LOG_FORMAT", "text")
    out = _Lines()
    got: list[float] = []
    with Node("timing_rx", RuntimeConfig(connect=[router]), log=Logger("timing_rx", out)) as rx, \
            Node("timing_tx", RuntimeConfig(connect=[router]), log=Logger("timing_tx", out)) as tx:
        rx.subscribe("ego/state", lambda m, _e: got.append(m.stamp), latest_only=latest_only)
        pub = tx.publisher("ego/state")
        stamp = iter(range(1, 10_000))
        wait_until(lambda: pub.put(_ego(float(next(stamp)))) is not None and len(got) >= 3, timeout=15)
    handled = [h for h in out.lines("handled") if h["stream"] == "ego/state"]
    published = [p for p in out.lines("published") if p["stream"] == "ego/state"]
    assert len(handled) >= 3 and len(published) >= len(handled)
    for h in handled:
        assert {"decode_ms", "wait_ms", "handler_ms", "handler_cpu_ms"} <= h.keys()
        assert all(float(h[k]) >= 0.0 for k in ("decode_ms", "wait_ms", "handler_ms", "handler_cpu_ms"))
    assert all(int(p["bytes"]) > 0 and float(p["encode_ms"]) >= 0.0 for p in published)


def test_no_timing_lines_at_info(router, monkeypatch):
    monkeypatch.setenv("GIVEWAY_LOG_LEVEL", "info")
    out = _Lines()
    got: list[float] = []
    with Node("quiet_rx", RuntimeConfig(connect=[router]), log=Logger("quiet_rx", out)) as rx, \
            Node("quiet_tx", RuntimeConfig(connect=[router])) as tx:
        rx.subscribe("ego/state", lambda m, _e: got.append(m.stamp))
        pub = tx.publisher("ego/state")
        stamp = iter(range(1, 10_000))
        wait_until(lambda: pub.put(_ego(float(next(stamp)))) is not None and len(got) >= 2, timeout=15)
    assert out.lines("handled") == [] and out.lines("published") == []


class _Cycle:
    def __init__(self) -> None:
        self.me = self


def test_settle_collects_garbage_first_then_freezes_what_lives(router):
    threshold = gc.get_threshold()
    kept = _Cycle()
    dropped = _Cycle()
    gone = weakref.ref(dropped)
    del dropped
    try:
        with Node("settle_probe", RuntimeConfig(connect=[router])) as node:
            gc.disable()  # the cycle must not be collected before settle does it
            try:
                assert gone() is not None
                node.settle()
            finally:
                gc.enable()
            assert gone() is None, "garbage present at settle was frozen instead of collected"
            assert gc.get_freeze_count() > 0 and gc.is_tracked(kept)
            assert gc.get_threshold()[0] == GC_YOUNG_THRESHOLD
    finally:
        gc.unfreeze()
        gc.set_threshold(*threshold)


def test_wait_for_lets_a_latest_only_handler_wait_for_another_streams_sample(router):
    from giveway.schemas.v1 import ObjectList

    egos: list[float] = []
    entered: list[float] = []
    waited: list[tuple[float, bool, float]] = []
    with Node("wait_rx", RuntimeConfig(connect=[router])) as rx, \
            Node("wait_tx", RuntimeConfig(connect=[router])) as tx:

        def on_objects(msg: ObjectList, _env) -> None:
            entered.append(msg.stamp)
            ok = rx.wait_for(lambda: bool(egos) and egos[-1] >= msg.stamp, timeout=5.0)
            waited.append((msg.stamp, ok, egos[-1] if egos else -1.0))

        rx.subscribe("ego/state", lambda m, _e: egos.append(m.stamp))
        rx.subscribe("perception/objects", on_objects, latest_only=True)
        ego_pub, objects_pub = tx.publisher("ego/state"), tx.publisher("perception/objects")
        stamp = iter(range(1, 10_000))
        assert wait_until(lambda: ego_pub.put(_ego(float(next(stamp)))) is not None and len(egos) >= 3,
                          timeout=15)
        # the objects of 500 s come first; their handler waits for the ego state of 500 s: an
        # ego state handled meanwhile (the node lock is free) does not end the wait
        objects_pub.put(ObjectList(stamp=500.0, objects=[]))
        assert wait_until(lambda: bool(entered), timeout=5)
        ego_pub.put(_ego(499.0))
        assert wait_until(lambda: egos[-1] == 499.0, timeout=5)
        assert waited == [], "the handler did not wait"
        ego_pub.put(_ego(500.0))
        assert wait_until(lambda: bool(waited), timeout=5)
        assert waited == [(500.0, True, 500.0)]
        # not from a thread that may have to receive what it waits for
        with pytest.raises(RuntimeError, match="latest_only"):
            rx.wait_for(lambda: True, 0.1)


def test_a_republish_of_latched_data_never_goes_out_after_a_newer_message(router):
    from giveway.schemas.v1 import EgoRoute

    def route(stamp: float) -> EgoRoute:
        return EgoRoute(stamp=stamp, waypoints=[(0.0, 0.0, 0.0), (10.0, 0.0, 0.0)], lane_ids=["a", "a"],
                        arc_length=[0.0, 10.0])

    sent: list[float] = []
    with Node("latch_tx", RuntimeConfig(connect=[router])) as tx:
        pub = tx.publisher("ego/route")
        pub.put(route(1.0))
        wire = pub._pub

        started, newer_sent = threading.Event(), threading.Event()

        class SlowWire:
            """The put of the republish is slow (a preempted thread): it goes on once the newer
            message went out, or after 0.3 s if that waits for it; what reaches the wire, in order."""

            def put(self, data: bytes) -> None:
                republishing = threading.current_thread().name == "republish"
                if republishing:
                    started.set()
                    newer_sent.wait(0.3)
                wire.put(data)
                sent.append(decode_envelope(data, EgoRoute).message.stamp)
                if not republishing:
                    newer_sent.set()

        pub._pub = SlowWire()
        republish = threading.Thread(target=pub._republish, name="republish")
        republish.start()
        assert started.wait(5)
        pub.put(route(2.0))  # the new route, while the republish of the old one is under way
        republish.join()
        pub._pub = wire
    assert sent == [1.0, 2.0]
