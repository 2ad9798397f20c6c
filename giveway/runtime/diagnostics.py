"""What a node reports about itself: counters, recent rejections, stale inputs, warnings."""

import threading
from collections import deque

from giveway.schemas.v1 import Diagnostics, Rejection

MAX_REPORTED_REJECTIONS = 100


class DiagnosticsBook:
    def __init__(self, service: str) -> None:
        self.service = service
        self._lock = threading.Lock()
        self._counters: dict[str, int] = {}
        self._rejections: deque[Rejection] = deque(maxlen=MAX_REPORTED_REJECTIONS)
        self._stale: set[str] = set()
        self._warnings: list[str] = []

    def count(self, name: str, n: int = 1) -> None:
        with self._lock:
            self._counters[name] = self._counters.get(name, 0) + n

    def reject(self, stream: str, reason: str, stamp: float) -> None:
        with self._lock:
            self._counters[f"rejected/{stream}"] = self._counters.get(f"rejected/{stream}", 0) + 1
            self._rejections.append(Rejection(stream=stream, reason=reason[:1000], stamp=max(stamp, 0.0)))

    def set_stale(self, inputs: set[str]) -> None:
        with self._lock:
            self._stale = set(inputs)

    def warn(self, text: str) -> None:
        with self._lock:
            if len(self._warnings) < 1000:
                self._warnings.append(text[:1000])

    def counter(self, name: str) -> int:
        with self._lock:
            return self._counters.get(name, 0)

    def snapshot(self, stamp: float) -> Diagnostics:
        with self._lock:
            return Diagnostics(
                stamp=stamp,
                service=self.service,
                counters=dict(list(self._counters.items())[:256]),
                rejections=list(self._rejections),
                stale_inputs=sorted(self._stale)[:32],
                warnings=list(self._warnings),
            )
