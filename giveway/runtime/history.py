"""The last few messages of a stream, looked up by stamp."""

from collections import deque
from typing import Generic, Protocol, TypeVar


class Stamped(Protocol):
    @property
    def stamp(self) -> float: ...


M = TypeVar("M", bound=Stamped)


class StampHistory(Generic[M]):
    """The latest ``size`` messages in arrival order. A consumer that pairs them with another
    stream's message uses the one of that message's instant (``at``), not whichever arrived
    last: which one arrived last depends on scheduling, the instant does not."""

    def __init__(self, size: int) -> None:
        self._items: deque[M] = deque(maxlen=size)
        self.arrived_at = -float("inf")  # [s] local monotonic clock: the latest's arrival

    def add(self, msg: M, arrived_at: float) -> None:
        self._items.append(msg)
        self.arrived_at = arrived_at

    @property
    def latest(self) -> M | None:
        return self._items[-1] if self._items else None

    def awaits(self, stamp: float, limit: float, now: float) -> bool:
        """The latest is behind ``stamp`` and the message of that instant is only late: the
        latest is within ``limit`` [s] of it in stamps, or arrived within ``limit`` before
        ``now`` (the stream is alive; after a jump in stamps, such as a simulator's next
        episode, the last one lies far behind). A missing message, or an old one from a
        silent stream, is not awaited."""
        latest = self.latest
        if latest is None or latest.stamp >= stamp:
            return False
        return now - self.arrived_at <= limit or stamp - latest.stamp <= limit

    def at(self, stamp: float) -> M | None:
        """The message nearest ``stamp`` of the two around it: the newest at or before it and
        the oldest at or after it (the earlier on a tie). Once a message at or after ``stamp``
        has arrived, both are there in any arrival order (a publisher's messages arrive in
        order), so the choice does not depend on what else has arrived."""
        before = after = None
        for msg in self._items:
            if msg.stamp <= stamp and (before is None or msg.stamp >= before.stamp):
                before = msg
            if msg.stamp >= stamp and (after is None or msg.stamp < after.stamp):
                after = msg
        if before is None or after is None:
            return before or after
        return before if stamp - before.stamp <= after.stamp - stamp else after
