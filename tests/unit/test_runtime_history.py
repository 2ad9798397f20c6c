"""StampHistory: the message of an instant, whatever arrived after it."""

from dataclasses import dataclass

from giveway.runtime.history import StampHistory


@dataclass(frozen=True)
class Msg:
    stamp: float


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


def test_a_message_is_awaited_only_while_late_and_its_stream_alive():
    h: StampHistory[Msg] = StampHistory(4)
    assert not h.awaits(1.0, 0.5, now=0.0)  # nothing ever came
    h.add(Msg(0.9), arrived_at=10.0)
    assert h.awaits(1.0, 0.5, now=10.1)  # 0.1 s behind
    assert not h.awaits(0.9, 0.5, now=10.1)  # caught up
    assert h.awaits(120.0, 0.5, now=10.2)  # a jump, but the stream is alive
    assert not h.awaits(120.0, 0.5, now=11.0)  # a jump and a silent stream
    assert h.awaits(1.3, 0.5, now=11.0)  # silent, but only 0.4 s behind
