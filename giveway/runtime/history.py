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

    def add(self, msg: M) -> None:
        self._items.append(msg)

    @property
    def latest(self) -> M | None:
        return self._items[-1] if self._items else None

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
