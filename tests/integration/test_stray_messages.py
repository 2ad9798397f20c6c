"""One stray message, or a producer restarted with a lower seq, into running services over
real Zenoh: the normal stream is answered again within 1 s.

A message's seq is ordered only within its producer's session (the envelope's
``session``, giveway.runtime.ordering). Before, the last seq per source never expired:
one valid ObjectList claiming ``sim_bridge`` with seq 2^62 had every later real one
rejected ("seq ... is not above 4611686018427387904") until the services restarted.

The feeder puts raw envelopes so that each case can set the session and seq on the wire
exactly as the producer it plays would: a stray message without a session, one that
copied the real producer's session, a producer restarted (a new session, its count far
lower: a clock stepped back), a producer without sessions restarted lower.
"""

import itertools
import threading
import time
from dataclasses import dataclass

import pytest
import zenoh
from conftest import wait_until

from giveway.runtime.config import RuntimeConfig, zenoh_config
from giveway.schemas import STREAMS, KeySpace, decode, encode
from giveway.schemas.v1 import (
    Clear,
    ObjectList,
    TrackedObject,
    Yield,
    YieldDecision,
)

KEYS = KeySpace("ego")
RATE_S = 0.1  # the real stream's period (10 Hz)
STRAY_SEQ = 2**62
BOUND_S = 1.0  # the normal stream is answered again within this after the stray


@dataclass(frozen=True)
class Stage:
    command: str
    source: str  # the producer its input claims to come from
    inp: str
    out: str

    def message(self, stamp: float, seq: int, *, stray: bool = False):
        if self.inp == "perception/objects":
            car = TrackedObject(track_id=1, x=-40.0, y=0.0, yaw=0.0, v=8.0, width=1.8, length=4.5)
            return ObjectList(stamp=stamp, objects=[car])
        variant = (
            Clear(stop_line="s1", stop_line_kind="yield", distance_to_stop_line=20.0)
            if stray
            else Yield(stop_line="s1", distance_to_stop_line=20.0, yield_to=[1], reason="real")
        )
        return YieldDecision(stamp=stamp, source_stamp=stamp, source_seq=seq, decision=variant)


PREDICTION = Stage("prediction", "sim_bridge", "perception/objects", "prediction/objects")
FSM = Stage("fsm", "yield_decider", "decision/yield", "behavior/state")


class Feeder:
    """The stage's input at 10 Hz as raw envelopes, and the answers' source_seq with the
    monotonic time each arrived."""

    def __init__(self, endpoint: str, stage: Stage, session: str | None, first_seq: int) -> None:
        self.stage = stage
        self.zs = zenoh.open(zenoh_config(RuntimeConfig(connect=[endpoint])))
        self.key = KEYS.stream(STREAMS[stage.inp])
        self.lock = threading.Lock()
        self.session = session
        self.seqs = itertools.count(first_seq)
        self.stamps = itertools.count(1000)
        self.sent: dict[int, float] = {}  # seq -> monotonic time it was put
        self.answers: dict[int, float] = {}  # source_seq -> monotonic time of the first answer
        self._stop = threading.Event()
        out = STREAMS[stage.out]
        self._sub = self.zs.declare_subscriber(
            KEYS.stream(out), lambda s: self._on_answer(decode(s.payload.to_bytes(), out.model))
        )
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _on_answer(self, msg) -> None:
        if msg.source_seq is not None:
            with self.lock:
                self.answers.setdefault(msg.source_seq, time.monotonic())

    def stamp(self) -> float:
        return next(self.stamps) * RATE_S

    def _run(self) -> None:
        while not self._stop.wait(RATE_S):  # the stream's rate, not a synchronisation
            with self.lock:
                seq, session = next(self.seqs), self.session
                self.sent[seq] = time.monotonic()
            self.put(self.stage.message(self.stamp(), seq), seq, session)

    def put(self, message, seq: int, session: str | None) -> None:
        data = encode(message, seq=seq, source=self.stage.source, session=session)
        self.zs.put(self.key, data, congestion_control=zenoh.CongestionControl.BLOCK)

    def restart(self, session: str | None, first_seq: int) -> float:
        """The producer run again: a new session (or none), a new count; returns when."""
        with self.lock:
            self.session, self.seqs = session, itertools.count(first_seq)
            return time.monotonic()

    def answered_after(self, t: float) -> float | None:
        """When the first answer to a message sent after ``t`` arrived."""
        with self.lock:
            times = [self.answers[s] for s, sent in self.sent.items() if sent > t and s in self.answers]
        return min(times) if times else None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._sub.undeclare()
        self.zs.close()


def _started(router, processes, stage: Stage, session: str | None, first_seq: int) -> Feeder:
    proc = processes.giveway(stage.command, "serve", "--connect", router, name=stage.command)
    feeder = Feeder(router, stage, session, first_seq)
    if not wait_until(lambda: feeder.answered_after(0.0) is not None, timeout=30):
        feeder.close()
        pytest.fail(f"{stage.command} never answered:\n{processes.log_of(proc)[-3000:]}")
    return feeder


def _recovery(feeder: Feeder, since: float) -> float:
    assert wait_until(lambda: feeder.answered_after(since) is not None, timeout=10), (
        "the normal stream was never answered again"
    )
    return feeder.answered_after(since) - since


@pytest.mark.parametrize("stage", [PREDICTION, FSM], ids=["prediction", "fsm"])
@pytest.mark.parametrize("copied_session", [False, True], ids=["sessionless-stray", "copied-session"])
def test_a_stray_high_seq_message_does_not_lock_the_stream(router, processes, stage, copied_session):
    feeder = _started(router, processes, stage, "real-run", 10**12)
    try:
        # between two real stamps: the stamp rules have nothing against it, only the seq
        stray = stage.message(feeder.stamp() - 0.5 * RATE_S, STRAY_SEQ, stray=True)
        at = time.monotonic()
        feeder.put(stray, STRAY_SEQ, "real-run" if copied_session else None)
        took = _recovery(feeder, at)
        assert took < BOUND_S, f"answered again {took:.2f} s after the stray"
    finally:
        feeder.close()


@pytest.mark.parametrize("stage", [PREDICTION, FSM], ids=["prediction", "fsm"])
@pytest.mark.parametrize("sessions", [True, False], ids=["new-session", "no-sessions"])
def test_a_producer_restarted_with_a_lower_seq_is_answered(router, processes, stage, sessions):
    feeder = _started(router, processes, stage, "first-run" if sessions else None, 10**12)
    try:
        at = feeder.restart("second-run" if sessions else None, 1)  # its clock stepped back
        took = _recovery(feeder, at)
        assert took < BOUND_S, f"answered again {took:.2f} s after the restart"
    finally:
        feeder.close()
