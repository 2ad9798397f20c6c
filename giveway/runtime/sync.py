"""Synchronising streams in pipeline time: pairing a step with the message of its instant,
parking a step whose pair is late, and restarting on a jump in pipeline time.

Pure: no Zenoh, no clock. ``now`` and arrival times are the caller's local monotonic clock
[s]; stamps are pipeline time [s]. A node shell asks what to do and does it: the yield
decider blocks its handler while a pair is late (``StampHistory.awaits``, then
``Node.wait_for`` on ``StampHistory.reached``), the FSM parks the step (``Parking``, released
on the pair's arrival or by a ``Node.after`` timeout); the decider and the FSM restart on
``time_jump``/``PipelineTime``, the prediction on ``SourceStamps`` and ``went_back``.
"""

from collections import deque
from typing import Generic, Protocol, TypeVar


class Stamped(Protocol):
    @property
    def stamp(self) -> float: ...


M = TypeVar("M", bound=Stamped)
S = TypeVar("S")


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

    def reached(self, stamp: float) -> bool:
        """The latest is at or after ``stamp``: the message of that instant is in."""
        latest = self.latest
        return latest is not None and latest.stamp >= stamp

    def awaits(self, stamp: float, limit: float, now: float) -> bool:
        """The latest is behind ``stamp`` and the message of that instant is only late: the
        latest is within ``limit`` [s] of it in stamps, or arrived within ``limit`` before
        ``now`` (the stream is alive; after a jump in stamps, such as a simulator's next
        episode, the last one lies far behind). A missing message, or an old one from a
        silent stream, is not awaited."""
        latest = self.latest
        if latest is None or self.reached(stamp):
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


class Parking(Generic[S]):
    """At most one step waiting for its pair: the message of its instant on the paired
    stream (``pairs``), while that is late (``StampHistory.awaits`` with ``limit``). It is
    released when the pair arrives (``paired``) or, unpaired, when its timeout runs out
    (``expire``) or a newer step comes (``take``): a step is never lost, and steps are taken
    in order."""

    def __init__(self, pairs: StampHistory, limit: float) -> None:
        self._pairs = pairs
        self._limit = limit  # [s] StampHistory.awaits
        self._parked: tuple[S, float] | None = None  # the step and its instant

    @property
    def parked(self) -> S | None:
        return None if self._parked is None else self._parked[0]

    def take(self) -> S | None:
        """Release the parked step unpaired, to be stepped before a newer one; None if none."""
        step, self._parked = self.parked, None
        return step

    def park(self, step: S, instant: float, now: float) -> bool:
        """Park ``step`` if its pair (of pipeline time ``instant``) is late: True when parked
        (the caller arms the timeout: ``expire``), False when it is to be stepped now. Call
        ``take`` first: a parked step is not replaced."""
        if self._parked is not None:
            raise RuntimeError("a step is parked already: take it first")
        if not self._pairs.awaits(instant, self._limit, now):
            return False
        self._parked = (step, instant)
        return True

    def paired(self, now: float) -> S | None:
        """After a message of the paired stream arrived: the parked step, released, once its
        pair is no longer late; None while it still is, or when none is parked."""
        if self._parked is None:
            return None
        step, instant = self._parked
        if self._pairs.awaits(instant, self._limit, now):
            return None
        self._parked = None
        return step

    def expire(self, step: S) -> bool:
        """The timeout of ``step``: True (released unpaired) if it is still the parked one;
        False if it was released already."""
        if self._parked is None or self._parked[0] is not step:
            return False
        self._parked = None
        return True


def time_jump(last: float | None, stamp: float, gap: float, *, rewinds: bool) -> float | None:
    """The jump in pipeline time from ``last`` to ``stamp`` [s] when it is a restart, else
    None: forwards by more than ``gap`` from any stream; backwards by more than ``gap`` only
    from a stream allowed to rewind (``rewinds``: one that comes back in time only after a
    confirmed source restart, not a single stray old message)."""
    if last is None:
        return None
    step = stamp - last
    return step if step > gap or (rewinds and -step > gap) else None


class PipelineTime:
    """A consumer's pipeline time: the newest input stamp, and the monotonic arrival of the
    input behind it (to run it on through silence). A jump of more than ``restart_gap``
    (``time_jump``) restarts it at the new stamp; the caller then restarts what it
    remembers. ``step_at`` gives the time steps are taken at: their own stamps, never earlier
    than the last step's within one drive."""

    def __init__(self, restart_gap: float, *, arrived_at: float) -> None:
        self.restart_gap = restart_gap
        self.now = 0.0
        self.arrived_at = arrived_at
        self.stepped = -float("inf")

    def advance(self, stamp: float, arrived_at: float, *, rewinds: bool = False) -> float | None:
        """Move pipeline time to ``stamp`` if it is later; returns the jump when it restarted."""
        jump = time_jump(self.now, stamp, self.restart_gap, rewinds=rewinds)
        if jump is not None:
            self.stepped = -float("inf")
        if jump is not None or stamp >= self.now:
            self.now, self.arrived_at = stamp, arrived_at
        return jump

    def step_at(self, stamp: float) -> float:
        self.stepped = max(self.stepped, stamp)
        return self.stepped

    def run_on(self, now: float) -> float:
        """Pipeline time at monotonic ``now`` when no input came since the newest."""
        return self.now + (now - self.arrived_at)


class InOrderRun:
    """Values that came in increasing order, counted up to ``confirm``: the rule by which a
    run of old messages (stamps far behind the newest, seqs below the last) is taken as a
    restart of their source, while a single stray one is not. A value at or below the last
    one of the run starts it again."""

    def __init__(self, confirm: int) -> None:
        self.confirm = confirm
        self._values: list[float] = []

    def __len__(self) -> int:
        return len(self._values)

    def add(self, value: float) -> bool:
        """Count ``value``: True when it completes the run (which then starts afresh)."""
        if self._values and value <= self._values[-1]:
            self._values = []
        self._values.append(value)
        if len(self._values) < self.confirm:
            return False
        self._values = []
        return True

    def clear(self) -> None:
        self._values = []


class SourceStamps:
    """Admission of one source's stamps in arrival order: later than the newest, not more
    than ``max_age`` behind it; an ObjectList more than ``restart_gap`` behind the newest is
    stale, unless it is the ``restart_confirm``-th in order of such (a simulator run again
    from t = 0, a replay restarted), which is admitted as the source's restart. One stray old
    message, or old ones between current ones, stays stale."""

    def __init__(self, *, max_age: float, restart_gap: float, restart_confirm: int) -> None:
        self.max_age = max_age
        self.restart_gap = restart_gap
        self.restart_confirm = restart_confirm
        self.newest: float | None = None
        # stamps far behind the newest, in order so far
        self._rewound = InOrderRun(restart_confirm)

    def admit(self, stamp: float) -> str | None:
        """None if ``stamp`` is admitted (it is then the newest), else the rejection reason."""
        newest = self.newest
        if newest is not None and stamp < newest - self.restart_gap:
            return self._rewinding(stamp, newest)
        self._rewound.clear()
        if newest is not None and stamp < newest - self.max_age:
            return (
                f"stale: stamp {stamp:.3f} is {newest - stamp:.3f} s older than "
                f"the newest {newest:.3f} (limit {self.max_age} s)"
            )
        if newest is not None and stamp <= newest:
            return f"out of order: stamp {stamp:.3f} is not after {newest:.3f}"
        self.newest = stamp
        return None

    def _rewinding(self, stamp: float, newest: float) -> str | None:
        if not self._rewound.add(stamp):
            return (
                f"stale: stamp {stamp:.3f} is {newest - stamp:.3f} s older than the newest "
                f"{newest:.3f}; {len(self._rewound)} of {self.restart_confirm} in order so far, "
                "then taken as a restart of the source"
            )
        self.newest = stamp
        return None


def went_back(last: float | None, stamp: float, gap: float) -> bool:
    """``stamp`` lies more than ``gap`` [s] behind ``last``: for a consumer of admitted stamps
    (``SourceStamps``), only a confirmed restart of the source comes this far back."""
    return last is not None and stamp < last - gap
