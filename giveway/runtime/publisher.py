"""A typed stream's publisher: encodes each message with its own seq, puts it, counts it;
latched streams are cached for late joiners and put again periodically."""

import itertools
import threading
import time
from typing import TYPE_CHECKING, Any

import zenoh
import zenoh.ext as zext
from pydantic import BaseModel

from giveway.schemas import STREAMS, encode
from giveway.schemas.registry import Stream

if TYPE_CHECKING:
    from giveway.runtime.node import Node

LATCH_HEARTBEAT_S = 0.5
LATCH_REPUBLISH_S = 2.0


def initial_seq() -> int:
    # Milliseconds since the epoch: only where a run's count starts, so that a seq (which
    # the pipeline copies into source_seq) names one message across restarts in traces.
    # Readers order by seq within a producer session only (giveway.runtime.ordering), so
    # a clock stepped back never makes a restarted producer's messages look old.
    return int(time.time() * 1000)


def counter_name(stream: Stream) -> str:
    """The stream's name on Diagnostics: its path, with the major version when that is not
    the one the pipeline uses (a node may serve an older version beside the current one)."""
    return stream.path if STREAMS[stream.path] is stream else f"{stream.path}@v{stream.major}"


class Publisher:
    def __init__(self, node: "Node", stream: Stream, key: str) -> None:
        self.stream = stream
        self.key = key
        self._name = counter_name(stream)
        self._node = node
        self._seq = itertools.count(initial_seq())
        if stream.latched:
            # Cache for late joiners; the heartbeat lets a subscriber that raced the
            # first publication notice what it missed and fetch it from the cache.
            self._pub: Any = zext.declare_advanced_publisher(
                node.session,
                key,
                cache=zext.CacheConfig(max_samples=1),
                sample_miss_detection=zext.MissDetectionConfig(heartbeat=LATCH_HEARTBEAT_S),
                publisher_detection=True,
            )
        else:
            # Block, not drop, while the link's queue is full: Zenoh's default drops a sample
            # that finds no room within 1 ms, and a large PredictedObjects on a loaded machine
            # did (a lockstep step went unanswered). Receivers take the newest (latest_only),
            # so a slow consumer costs freshness, never a silent loss.
            self._pub = node.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        self._last: tuple[BaseModel, float | None] | None = None
        # put and the periodic republish of latched data from the timer thread: without it a
        # republish that read the old message could send it after a new one went out, and
        # subscribers would hold the old one until the next republish
        self._put_lock = threading.Lock()
        if stream.latched:
            # The advanced subscriber's history query can still race a subscriber that
            # appears while the publisher does (seen on loaded machines): latched data is
            # also put again periodically, with a new seq, until it is replaced.
            node.every(LATCH_REPUBLISH_S, self._republish)

    def _republish(self) -> None:
        with self._put_lock:
            if self._last is not None:
                message, stamp = self._last
                self._send(message, stamp)

    def put(self, message: BaseModel, *, stamp: float | None = None) -> int:
        if not isinstance(message, self.stream.model):
            raise TypeError(f"{self.key} carries {self.stream.schema}, not {type(message).__name__}")
        if not self.stream.latched:
            return self._send(message, stamp)
        with self._put_lock:
            self._last = (message, stamp)
            return self._send(message, stamp)

    def _send(self, message: BaseModel, stamp: float | None) -> int:
        seq = next(self._seq)
        timed = self._node.log.enabled("debug")
        t0 = time.perf_counter() if timed else 0.0
        data = encode(message, seq=seq, source=self._node.service, stamp=stamp, session=self._node.session_id)
        t1 = time.perf_counter() if timed else 0.0
        self._pub.put(data)
        self._node.diagnostics.count(f"published/{self._name}")
        if timed:
            self._node.log.debug("published", stream=self._name, bytes=len(data),
                                 encode_ms=(t1 - t0) * 1e3, put_ms=(time.perf_counter() - t1) * 1e3)
        return seq

    def undeclare(self) -> None:
        self._pub.undeclare()
