"""The sync core with a fake clock: pairing a step with the message of its instant, awaiting
a late pair, parking and releasing a step, restarting on jumps in pipeline time, and a
source's restart confirmed by messages in order."""

import itertools
from dataclasses import dataclass

import pytest

from giveway.runtime.sync import Parking, PipelineTime, SourceStamps, StampHistory, time_jump, went_back


@dataclass(frozen=True)
class Msg:
    stamp: float


class Clock:
    """A fake monotonic clock [s] with timers, as Node.after runs them."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t
        self.timers: list[tuple[float, object]] = []

    def after(self, delay: float, fn) -> None:
        self.timers.append((self.t + delay, fn))

    def advance(self, dt: float) -> None:
        self.t += dt
        due = [fn for at, fn in self.timers if at <= self.t]
        self.timers = [(at, fn) for at, fn in self.timers if at > self.t]
        for fn in due:
            fn()


# -- pairing by instant ------------------------------------------------------------------


def test_the_message_of_an_instant_does_not_depend_on_later_arrivals():
    h: StampHistory[Msg] = StampHistory(4)
    assert h.at(1.0) is None and h.latest is None
    h.add(Msg(0.9), 0.0)
    h.add(Msg(1.0), 0.0)
    assert h.at(1.0) == Msg(1.0)
    h.add(Msg(1.1), 0.0)  # perception latency: the objects of 1.0 come after the ego state of 1.1
    assert h.at(1.0) == Msg(1.0) and h.latest == Msg(1.1)
    # between two: the nearer, the earlier on a tie
    assert h.at(1.07) == Msg(1.1) and h.at(1.03) == Msg(1.0) and h.at(1.05) == Msg(1.0)
    # after a jump the new instant's message, however far the old ones lie behind
    h.add(Msg(120.0), 0.0)
    assert h.at(119.95) == Msg(120.0) and h.at(200.0) == Msg(120.0)
    # only the latest 4 are kept: before all of them, the earliest kept
    h.add(Msg(120.1), 0.0)
    assert h.at(0.0) == Msg(1.0)


@pytest.mark.parametrize("order", list(itertools.permutations([0.9, 1.0, 1.1, 1.2])))
def test_a_step_is_paired_by_its_instant_in_any_arrival_order(order):
    """Whatever order the pair stream's messages came in, and whenever the step asks once its
    instant's message is in, it gets the message of its instant."""
    h: StampHistory[Msg] = StampHistory(8)
    for i, stamp in enumerate(order):
        h.add(Msg(stamp), float(i))
        if 1.0 in order[: i + 1]:
            assert h.at(1.0) == Msg(1.0)
    assert h.at(1.04) == Msg(1.0) and h.at(1.06) == Msg(1.1) and h.at(5.0) == Msg(1.2)
    assert h.latest == Msg(order[-1])


def test_a_message_is_awaited_only_while_late_and_its_stream_alive():
    h: StampHistory[Msg] = StampHistory(4)
    assert not h.awaits(1.0, 0.5, now=0.0)  # nothing ever came
    assert not h.reached(1.0)
    h.add(Msg(0.9), arrived_at=10.0)
    assert h.awaits(1.0, 0.5, now=10.1)  # 0.1 s behind
    assert not h.awaits(0.9, 0.5, now=10.1)  # caught up
    assert h.awaits(120.0, 0.5, now=10.2)  # a jump, but the stream is alive
    assert not h.awaits(120.0, 0.5, now=11.0)  # a jump and a silent stream
    assert h.awaits(1.3, 0.5, now=11.0)  # silent, but only 0.4 s behind
    assert h.reached(0.9) and h.reached(0.5) and not h.reached(1.0)


# -- parking and release -----------------------------------------------------------------


class ParkingShell:
    """What the FSM's shell does with Parking: steps each decision now, or parks it and arms
    its timeout; a newer decision steps a parked one first. ``steps``: (decision, how)."""

    def __init__(self, clock: Clock, *, limit: float = 0.5, timeout: float = 0.1) -> None:
        self.clock = clock
        self.timeout = timeout
        self.egos: StampHistory[Msg] = StampHistory(8)
        self.parking: Parking[str] = Parking(self.egos, limit)
        self.steps: list[tuple[str, str]] = []

    def ego(self, stamp: float) -> None:
        self.egos.add(Msg(stamp), self.clock.t)
        paired = self.parking.paired(self.clock.t)
        if paired is not None:
            self.steps.append((paired, "paired"))

    def decision(self, name: str, instant: float) -> None:
        parked = self.parking.take()
        if parked is not None:
            self.steps.append((parked, "unpaired"))
        if self.parking.park(name, instant, self.clock.t):
            self.clock.after(self.timeout, lambda: self._expire(name))
            return
        self.steps.append((name, "now"))

    def _expire(self, name: str) -> None:
        if self.parking.expire(name):
            self.steps.append((name, "unpaired"))


def test_a_step_ahead_of_its_pair_is_parked_and_released_when_the_pair_arrives():
    clock = Clock()
    shell = ParkingShell(clock)
    shell.ego(1.0)
    shell.decision("a", 1.0)  # its pair is in: stepped now
    shell.decision("b", 1.1)  # ahead of the pair stream: parked
    assert shell.steps == [("a", "now")] and shell.parking.parked == "b"
    clock.advance(0.03)
    shell.ego(1.05)  # still behind its instant: stays parked
    assert shell.parking.parked == "b"
    shell.ego(1.1)
    assert shell.steps == [("a", "now"), ("b", "paired")] and shell.parking.parked is None
    clock.advance(0.2)  # its timeout runs out after the release: nothing more
    assert shell.steps == [("a", "now"), ("b", "paired")]


def test_a_parked_step_whose_pair_never_comes_is_released_at_its_timeout():
    clock = Clock()
    shell = ParkingShell(clock)
    shell.ego(1.0)
    shell.decision("a", 1.1)
    clock.advance(0.09)
    assert shell.steps == [] and shell.parking.parked == "a"
    clock.advance(0.02)
    assert shell.steps == [("a", "unpaired")] and shell.parking.parked is None
    # a pair arriving after that releases nothing
    shell.ego(1.1)
    assert shell.steps == [("a", "unpaired")]


def test_a_newer_step_releases_the_parked_one_first():
    clock = Clock()
    shell = ParkingShell(clock)
    shell.ego(1.0)
    shell.decision("a", 1.1)
    clock.advance(0.05)
    shell.decision("b", 1.2)  # a's pair still not in: a is stepped first, b parked
    assert shell.steps == [("a", "unpaired")] and shell.parking.parked == "b"
    clock.advance(0.06)  # a's timeout: a is gone already, b stays parked
    assert shell.steps == [("a", "unpaired")] and shell.parking.parked == "b"
    shell.ego(1.2)
    assert shell.steps == [("a", "unpaired"), ("b", "paired")]
    shell.decision("c", 1.2)
    assert shell.steps[-1] == ("c", "now")


def test_a_step_is_parked_only_while_its_pair_is_late_and_the_stream_alive():
    clock = Clock()
    shell = ParkingShell(clock)
    shell.decision("a", 1.0)  # no pair ever came: not waited for
    shell.ego(1.0)
    clock.advance(1.0)  # the pair stream falls silent
    shell.decision("b", 60.0)  # far ahead of a silent stream: not waited for
    shell.decision("c", 1.3)  # silent, but only 0.3 s behind: late
    assert shell.steps == [("a", "now"), ("b", "now")] and shell.parking.parked == "c"
    shell.ego(2.0)
    shell.decision("d", 61.0)  # a jump, but the stream is alive: late
    assert shell.parking.parked == "d"
    assert shell.steps == [("a", "now"), ("b", "now"), ("c", "paired")]


def test_parking_keeps_at_most_one_step():
    egos: StampHistory[Msg] = StampHistory(4)
    egos.add(Msg(1.0), 0.0)
    parking: Parking[str] = Parking(egos, 0.5)
    assert parking.take() is None and parking.paired(0.0) is None and not parking.expire("x")
    assert parking.park("a", 1.1, 0.0)
    with pytest.raises(RuntimeError, match="take it first"):
        parking.park("b", 1.2, 0.0)
    assert not parking.expire("b")  # only the parked one's own timeout releases it
    assert parking.take() == "a" and parking.parked is None


# -- restarts on jumps in pipeline time -----------------------------------------------------


def test_a_jump_forwards_restarts_from_any_stream_backwards_only_from_one_allowed_to_rewind():
    assert time_jump(None, 100.0, 5.0, rewinds=True) is None  # nothing before
    assert time_jump(100.0, 104.0, 5.0, rewinds=False) is None
    assert time_jump(100.0, 105.0, 5.0, rewinds=False) is None  # more than the gap, not as much
    assert time_jump(100.0, 120.0, 5.0, rewinds=False) == pytest.approx(20.0)
    assert time_jump(100.0, 120.0, 5.0, rewinds=True) == pytest.approx(20.0)
    assert time_jump(100.0, 80.0, 5.0, rewinds=False) is None
    assert time_jump(100.0, 80.0, 5.0, rewinds=True) == pytest.approx(-20.0)
    assert time_jump(100.0, 96.0, 5.0, rewinds=True) is None


def test_pipeline_time_restarts_on_a_jump_and_steps_never_go_back_within_a_drive():
    t = PipelineTime(5.0, arrived_at=10.0)
    assert t.now == 0.0 and t.run_on(10.5) == pytest.approx(0.5)
    # the first input after start-up, 100 s after pipeline time 0, is a restart too
    assert t.advance(100.0, 11.0) == pytest.approx(100.0)
    assert t.now == 100.0 and t.arrived_at == 11.0
    assert t.step_at(100.0) == 100.0 and t.step_at(99.9) == 100.0  # steps never go back
    assert t.advance(100.1, 11.1) is None and t.now == 100.1
    # an older input neither moves pipeline time nor its arrival
    assert t.advance(100.05, 11.2, rewinds=True) is None
    assert (t.now, t.arrived_at) == (100.1, 11.1)
    assert t.run_on(12.1) == pytest.approx(101.1)
    # 50 s back: not from a stream that may not rewind (a stray old EgoState)...
    assert t.advance(50.1, 12.0) is None and t.now == 100.1 and t.step_at(50.1) == 100.0
    # ... but from one that may (a decision of a restarted source): the step time restarts too
    assert t.advance(50.1, 12.1, rewinds=True) == pytest.approx(-50.0)
    assert (t.now, t.arrived_at) == (50.1, 12.1)
    assert t.step_at(50.1) == 50.1
    # forwards from any stream
    assert t.advance(170.0, 12.2) == pytest.approx(119.9)
    assert t.now == 170.0 and t.step_at(160.0) == 160.0


# -- a source's restart, confirmed in order ------------------------------------------------


def _stamps(confirm: int = 3) -> SourceStamps:
    return SourceStamps(max_age=1.0, restart_gap=5.0, restart_confirm=confirm)


def test_stamps_are_admitted_in_order_and_not_stale():
    s = _stamps()
    assert s.admit(100.0) is None and s.admit(100.1) is None and s.newest == 100.1
    assert s.admit(100.1) == "out of order: stamp 100.100 is not after 100.100"
    assert s.admit(100.05) == "out of order: stamp 100.050 is not after 100.100"
    assert s.admit(98.0) == "stale: stamp 98.000 is 2.100 s older than the newest 100.100 (limit 1.0 s)"
    assert s.newest == 100.1


def test_a_single_stray_old_message_stays_stale():
    s = _stamps()
    s.admit(100.0)
    reason = s.admit(50.0)
    assert reason is not None and reason.startswith("stale: stamp 50.000 is 50.000 s older than the newest 100.000")
    assert "1 of 3 in order so far, then taken as a restart of the source" in reason
    assert s.admit(100.1) is None  # the source goes on: the count starts again
    assert "1 of 3" in (s.admit(1.0) or "")
    assert s.admit(100.2) is None
    assert "1 of 3" in (s.admit(1.1) or "")  # old ones between current ones never restart
    assert s.newest == 100.2


def test_restart_confirm_old_messages_in_order_are_a_restart_of_the_source():
    s = _stamps()
    s.admit(100.0)
    assert "1 of 3" in (s.admit(1.0) or "")
    assert "2 of 3" in (s.admit(1.1) or "")
    assert s.admit(1.2) is None and s.newest == 1.2  # the third: admitted, the new time
    assert s.admit(1.3) is None
    assert s.admit(1.3) is not None  # and in order from there
    one = _stamps(confirm=1)
    one.admit(100.0)
    assert one.admit(1.0) is None and one.newest == 1.0


def test_an_old_message_out_of_order_starts_the_count_again():
    s = _stamps()
    s.admit(100.0)
    s.admit(1.0)
    assert "2 of 3" in (s.admit(1.1) or "")
    assert "1 of 3" in (s.admit(1.05) or "")  # not after the last: counted from itself
    assert "2 of 3" in (s.admit(1.2) or "")
    assert s.admit(1.3) is None and s.newest == 1.3


def test_a_consumer_of_admitted_stamps_restarts_only_on_a_confirmed_rewind():
    assert not went_back(None, 1.0, 5.0)
    assert not went_back(100.0, 95.0, 5.0) and not went_back(100.0, 200.0, 5.0)
    assert went_back(100.0, 1.2, 5.0)
