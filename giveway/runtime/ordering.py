"""Sequence order of a stream's samples, per producer session. Pure: no Zenoh, no clock.

A producer's ``seq`` counts up within one run of it, its session (the envelope's
``session``; None from producers older than sessions). Order is checked only within a
session, so a message of another session, valid or stray, never moves what the next
message of this one must exceed, and a restarted producer (a new session) is taken at
once whatever its seq. Which message is fresh is the stamps' business (each service
checks its inputs' stamps), not the counter's.

Within a session, a seq at or below the last one is a duplicate or out of order and
rejected, unless ``confirm`` of them came in a row, each above the one before: then the
counter went backwards for good (a stray message with a huge seq that copied the
session, a producer without sessions restarted), and the run is taken as that producer's
new count, as a source's restart is taken from its stamps. One stray old message, or old
ones between current ones, stays rejected.

At most ``capacity`` sessions are remembered (the least recently seen is forgotten
first), so messages from ever new sessions or sources cannot grow the book without bound.
"""

from collections import OrderedDict
from dataclasses import dataclass

from giveway.runtime.sync import InOrderRun

RESTART_CONFIRM = 3  # [count] in-order messages below the last seq taken as a new count
CAPACITY = 64  # [count] (source, session) pairs remembered per stream


@dataclass
class _Count:
    last: int
    behind: InOrderRun  # seqs below ``last``, in order so far


class SeqOrder:
    def __init__(self, confirm: int = RESTART_CONFIRM, capacity: int = CAPACITY) -> None:
        if confirm < 1 or capacity < 1:
            raise ValueError("confirm and capacity must be at least 1")
        self.confirm = confirm
        self.capacity = capacity
        self._counts: OrderedDict[tuple[str, str | None], _Count] = OrderedDict()
        self.restarts = 0  # counts taken as restarted within a session

    def check(self, source: str, session: str | None, seq: int) -> str | None:
        """None if the sample is in order (and it is recorded), else why it is rejected."""
        key = (source, session)
        count = self._counts.get(key)
        if count is None:
            self._counts[key] = _Count(seq, InOrderRun(self.confirm))
            if len(self._counts) > self.capacity:
                self._counts.popitem(last=False)
            return None
        self._counts.move_to_end(key)
        if seq > count.last:
            count.last = seq
            count.behind.clear()
            return None
        if seq == count.last:
            return f"seq {seq} from {_who(source, session)} is not above {count.last} (duplicate)"
        if not count.behind.add(seq):
            return (
                f"seq {seq} from {_who(source, session)} is not above {count.last} (out of order; "
                f"{len(count.behind)} of {self.confirm} in order below it so far, then taken as a new count)"
            )
        count.last = seq
        self.restarts += 1
        return None


def _who(source: str, session: str | None) -> str:
    return source if session is None else f"{source} (session {session})"
