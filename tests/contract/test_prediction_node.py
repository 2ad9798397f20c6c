"""The prediction service as a real process over real Zenoh: answers, rejects bad input."""

import math
import threading

import msgpack
import numpy as np
import pytest
from conftest import wait_until

from giveway.runtime import Node, RuntimeConfig
from giveway.schemas import STREAMS, encode, v1, v2
from giveway.schemas.v1 import ObjectList, TrackedObject
from giveway.schemas.v1.common import MAX_AGENTS
from giveway.schemas.v3 import PredictedObjects
from giveway.testing.prediction_scenes import stop_lines_at, t_junction


class Harness:
    def __init__(self, router: str) -> None:
        self.node = Node("contract_feeder", RuntimeConfig(connect=[router]))
        self.replies: list[PredictedObjects] = []
        self.v1_replies: list[v1.PredictedObjects] = []
        self.v2_replies: list[v2.PredictedObjects] = []
        self.diags: list = []
        self.lock = threading.Lock()
        self.objects = self.node.publisher("perception/objects")
        self.node.subscribe("prediction/objects", self._on_reply)
        self.node.subscribe("prediction/objects", self._on_v1_reply, major=1)
        self.node.subscribe("prediction/objects", self._on_v2_reply, major=2)
        self.node.subscribe_diagnostics(self._on_diag)
        self.key = self.node.keys.stream(STREAMS["perception/objects"])

    def _on_reply(self, msg, env) -> None:
        with self.lock:
            self.replies.append(msg)

    def _on_v1_reply(self, msg, env) -> None:
        with self.lock:
            self.v1_replies.append(msg)

    def _on_v2_reply(self, msg, env) -> None:
        with self.lock:
            self.v2_replies.append(msg)

    def _on_diag(self, msg, env) -> None:
        if msg.service == "prediction":
            with self.lock:
                self.diags.append(msg)

    def reply_to(self, stamp: float, timeout: float = 15.0) -> PredictedObjects:
        """Publish ObjectLists at increasing stamps from ``stamp`` until one is answered."""
        sent: list[float] = []

        def answered() -> bool:
            with self.lock:
                if any(r.source_stamp in sent for r in self.replies):
                    return True
            sent.append(stamp + 0.01 * len(sent))
            self.objects.put(objects_at(sent[-1]))
            return False

        assert wait_until(answered, timeout=timeout, interval=0.2), "prediction never answered"
        with self.lock:
            return next(r for r in self.replies if r.source_stamp in sent)

    def latest_diag(self):
        with self.lock:
            return self.diags[-1] if self.diags else None


def objects_at(stamp: float, x: float = -60.0) -> ObjectList:
    return ObjectList(
        stamp=stamp,
        objects=[
            TrackedObject(track_id=1, x=x, y=0.0, yaw=0.0, v=10.0, width=1.8, length=4.5),
            TrackedObject(track_id=2, x=40.0, y=40.0, yaw=1.0, v=3.0, width=1.8, length=4.5),
        ],
    )


@pytest.fixture
def harness(router, processes):
    proc = processes.giveway("prediction", "serve", "--connect", router, name="prediction")
    h = Harness(router)
    yield h, proc
    h.node.close()


def test_predicts_without_then_with_map_and_rejects_bad_input(harness):
    h, proc = harness
    # No map yet: constant velocity for everyone, and map/lanes reported stale.
    first = h.reply_to(10.0)
    assert isinstance(first, PredictedObjects)
    assert PredictedObjects.model_validate(first.model_dump()) == first
    assert all(m.trajectory.shape[1:] == (5,) for o in first.objects for m in o.modes)
    assert all(m.kind == "constant_velocity" for o in first.objects for m in o.modes)
    assert first.stamp == first.source_stamp and first.source_seq > 0
    assert [o.object.track_id for o in first.objects] == [1, 2]
    assert first.map is None  # said, so the decider does not take them for lane-less agents
    assert wait_until(
        lambda: h.latest_diag() is not None and "map/lanes" in h.latest_diag().stale_inputs
    )

    lanes = t_junction()
    lanes_pub = h.node.publisher("map/lanes")
    stops_pub = h.node.publisher("map/stop_lines")
    lanes_pub.put(lanes)
    stops_pub.put(stop_lines_at(lanes, ["A"]))

    def lane_modes() -> bool:
        # the lanes may be in before their stop lines: until both are, no map is named
        reply = h.reply_to(20.0 + len(h.replies))
        return reply.map is not None and any(m.kind != "constant_velocity" for m in reply.objects[0].modes)

    assert wait_until(lane_modes, timeout=20.0, interval=0.2)
    reply = h.replies[-1]
    car = reply.objects[0]
    assert {m.kind for m in car.modes} >= {"forward", "right"}
    assert abs(sum(m.probability for m in car.modes) - 1.0) <= 1e-3
    assert [m.kind for m in reply.objects[1].modes] == ["constant_velocity"]
    assert (reply.map.map_id, reply.map.content_hash) == (lanes.map_id, lanes.content_hash)
    assert wait_until(lambda: "map/lanes" not in h.latest_diag().stale_inputs)

    # Bad input of every kind.
    stamp = reply.source_stamp
    h.node.session.put(h.key, b"\x00garbage\xff")
    body = msgpack.unpackb(encode(objects_at(stamp + 1.0), seq=2**40, source="evil"), raw=False)
    body["version"] = [9, 0]
    h.node.session.put(h.key, msgpack.packb(body, use_bin_type=True))
    nan = ObjectList.model_construct(
        stamp=stamp + 1.0,
        objects=[
            TrackedObject.model_construct(
                track_id=1,
                x=math.nan,
                y=0.0,
                z=0.0,
                yaw=0.0,
                v=1.0,
                width=1.8,
                length=4.5,
                height=1.5,
                object_class="car",
            )
        ],
    )
    h.node.session.put(h.key, encode(nan, seq=2**40 + 1, source="evil"))
    crowd = ObjectList.model_construct(
        stamp=stamp + 1.0,
        objects=[
            TrackedObject(track_id=i, x=float(i), y=0.0, yaw=0.0, v=1.0, width=1.8, length=4.5)
            for i in range(10 * MAX_AGENTS)
        ],
    )
    h.node.session.put(h.key, encode(crowd, seq=2**40 + 2, source="evil"))
    h.objects.put(objects_at(stamp - 5.0))  # stale
    h.objects.put(objects_at(stamp - 0.005))  # out of order

    def rejected() -> bool:
        d = h.latest_diag()
        return d is not None and d.counters.get("rejected/perception/objects", 0) >= 6

    assert wait_until(rejected, timeout=15.0), h.latest_diag()
    reasons = " | ".join(r.reason for r in h.latest_diag().rejections)
    for needle in (
        "msgpack",
        "major version 9",
        "stale",
        "out of order",
        "finite",
        str(MAX_AGENTS),
    ):
        assert needle.lower() in reasons.lower(), (needle, reasons)

    # Still answering, still alive.
    after = h.reply_to(stamp + 2.0)
    assert after.objects[0].modes and proc.poll() is None

    # v3 only by default: no v1 or v2 publisher at all
    published = h.latest_diag().counters
    assert published.get("published/prediction/objects", 0) > 0
    assert "published/prediction/objects@v1" not in published and not h.v1_replies
    assert "published/prediction/objects@v2" not in published and not h.v2_replies


def test_publishes_v1_and_v2_beside_v3_when_asked(router, processes):
    proc = processes.giveway(
        "prediction", "serve", "--connect", router, "--set", "publish_v1=true", "--set", "publish_v2=true",
        name="prediction",
    )
    h = Harness(router)
    try:
        lanes = t_junction()
        h.node.publisher("map/lanes").put(lanes)
        h.node.publisher("map/stop_lines").put(stop_lines_at(lanes, ["A"]))

        def answered_in(replies: list) -> bool:
            reply = h.reply_to(30.0 + len(h.replies))
            with h.lock:
                return any(r.source_seq == reply.source_seq for r in replies)

        for older in (h.v1_replies, h.v2_replies):
            assert wait_until(lambda older=older: answered_in(older), timeout=20.0, interval=0.2)
            with h.lock:
                old = next(r for r in reversed(older) if any(n.source_seq == r.source_seq for n in h.replies))
                new = next(n for n in h.replies if n.source_seq == old.source_seq)
            assert (old.stamp, old.source_stamp) == (new.stamp, new.source_stamp)
            for a, b in zip(old.objects, new.objects, strict=True):
                assert a.object.model_dump() == b.object._asdict() and a.lane_ids == b.lane_ids
                assert [m.kind for m in a.modes] == [m.kind for m in b.modes]
                for m, n in zip(a.modes, b.modes, strict=True):
                    assert m.probability == n.probability and m.lane_ids == n.lane_ids
                    if older is h.v1_replies:
                        assert m.trajectory == [tuple(p) for p in n.trajectory.tolist()]
                    else:
                        assert np.array_equal(m.trajectory, n.trajectory)
            assert isinstance(old, v1.PredictedObjects if older is h.v1_replies else v2.PredictedObjects)
        counters = lambda: h.latest_diag().counters if h.latest_diag() is not None else {}  # noqa: E731
        assert wait_until(
            lambda: counters().get("published/prediction/objects@v1", 0) > 0
            and counters().get("published/prediction/objects@v2", 0) > 0
        )
        assert proc.poll() is None
    finally:
        h.node.close()


def test_a_source_run_again_from_an_earlier_time_restarts_the_tracks(harness):
    """A simulator run again from t = 1 while prediction runs on: its first ObjectLists are
    stale until restart_confirm (3) of them came in order; then the tracks restart on the new
    time and it is answered again. One stray old ObjectList among current ones stays stale."""
    h, proc = harness
    first = h.reply_to(100.0)
    h.objects.put(objects_at(50.0))  # a stray: stale, no restart
    h.reply_to(first.source_stamp + 0.5)
    stamps = [1.0, 1.1, 1.2]
    for stamp in stamps:  # in this order: admission sees them in arrival order
        h.objects.put(objects_at(stamp))

    def answered(stamp: float) -> bool:
        with h.lock:
            return any(r.source_stamp == stamp for r in h.replies)

    assert wait_until(lambda: answered(stamps[-1]), timeout=10), "the third in order was not answered"
    assert not answered(stamps[0]) and not answered(stamps[1]) and not answered(50.0)
    after = h.reply_to(1.3)  # and on from there
    assert after.objects[0].modes

    def restarted() -> bool:
        d = h.latest_diag()
        return d is not None and d.counters.get("restarts", 0) == 1

    assert wait_until(restarted, timeout=10), h.latest_diag()
    reasons = " | ".join(r.reason for r in h.latest_diag().rejections)
    assert "1 of 3 in order so far" in reasons and "2 of 3 in order so far" in reasons, reasons
    assert proc.poll() is None
