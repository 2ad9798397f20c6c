"""Put a recording's input streams back on the bus, as recorded or in lockstep, and collect
the services' new answers.

Inputs go out with the recorded payloads and stamps through fresh publishers (new producer
sessions, new sequence numbers; ``seq_map`` names the recorded number behind each new one).
Latched streams (maps, route) are put when their content changes, not at every periodic
republish the recording holds.

Lockstep (``perception/objects`` among the streams) is the bridge's: every recorded
ObjectList is a step; the inputs recorded before it go out first, then it, then the player
waits for the FSM's BehaviorState answering it (up to ``lockstep_timeout``) before the next.
It starts at ``since``: by default after the recording's first pipeline-time jump of more
than the services' ``restart_gap`` (the bridge's warm-up makes one once the pipeline is up;
what the recorded services said before it was start-up timing). Before that step the player
warms the pipeline up as the bridge does (ego at its pose of that step, no objects) at
pipeline times ending ``WARMUP_RESTART_GAP`` before it, so the services restart there as
the recorded ones did.
"""

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from giveway.record.compare import Answer
from giveway.record.reader import Recorded
from giveway.runtime.config import RuntimeConfig
from giveway.runtime.node import Node
from giveway.runtime.publisher import Publisher
from giveway.schemas import Envelope
from giveway.schemas.v1 import BehaviorState, EgoState, ObjectList, YieldDecision
from giveway.sim.params import BridgeParams
from giveway.sim.pipeline import PipelineLink
from giveway.sim.warmup import WARMUP_LEAD, WARMUP_RESTART_GAP

WARMUP_SPAN = WARMUP_LEAD  # [s] pipeline time the player's warm-up may start before the first step
WARMUP_WAIT = 0.2  # [s] wall time a warm-up frame waits for its answer
WARMUP_PERIOD = 0.1  # [s] wall time per warm-up frame at least (10 Hz, the frames' pipeline-time step)

LINK_STREAMS = ("ego/state", "ego/route", "perception/objects")  # what the bridge's link publishes
OUTPUTS = ("decision/yield", "behavior/state")


@dataclass
class PlayResult:
    steps: int = 0
    unanswered: int = 0
    published: dict[str, int] = field(default_factory=dict)
    answers: list[Answer] = field(default_factory=list)


class PlayLink(PipelineLink):
    """The bridge's side of the bus that also keeps every answer (decision and behaviour
    state) in the recorded run's numbering."""

    def __init__(self, runtime: RuntimeConfig) -> None:
        self.seq_map: dict[int, int] = {}  # new ObjectList seq -> recorded seq
        self.collected: list[Answer] = []
        self._lock = threading.Condition()
        super().__init__(runtime, on_decision=self._keep_decision)

    def _keep(self, path: str, msg: YieldDecision | BehaviorState) -> None:
        if msg.source_stamp is None:
            return
        seq = None if msg.source_seq is None else self.seq_map.get(msg.source_seq, msg.source_seq)
        with self._lock:
            self.collected.append(Answer(path, msg.source_stamp, seq, msg.model_dump(mode="json")))
            self._lock.notify_all()

    def _keep_decision(self, msg: YieldDecision) -> None:
        self._keep("decision/yield", msg)

    def _on_behavior(self, msg: BehaviorState, env: Envelope) -> None:
        super()._on_behavior(msg, env)
        self._keep("behavior/state", msg)

    def wait_answers(self, ready: Callable[[list[Answer]], bool], timeout: float) -> bool:
        with self._lock:
            return self._lock.wait_for(lambda: ready(self.collected), timeout)


class Player:
    """``play(messages)`` puts them on the bus; ``close()`` ends its sessions."""

    def __init__(self, runtime: RuntimeConfig, bridge: BridgeParams) -> None:
        self.runtime, self.bridge = runtime, bridge
        self.link = PlayLink(runtime)
        self._nodes: dict[str, Node] = {}
        self._pubs: dict[str, Publisher] = {}
        self._latched: dict[str, object] = {}
        self.result = PlayResult()

    def _publisher(self, rec: Recorded) -> Publisher:
        """A publisher of the recorded stream, in a node named after its recorded source."""
        if rec.key not in self._pubs:
            source = rec.envelope.source
            if source not in self._nodes:
                self._nodes[source] = Node(source, self.runtime)
            self._pubs[rec.key] = self._nodes[source].publisher(rec.stream.path, major=rec.stream.major)
        return self._pubs[rec.key]

    def put(self, rec: Recorded) -> int | None:
        """Put one recorded message; its new seq, or None when a latched stream's content
        did not change (a periodic republish in the recording)."""
        msg = rec.envelope.message
        if rec.stream.latched:
            if self._latched.get(rec.key) == msg:
                return None
            self._latched[rec.key] = msg
        path = rec.stream.path
        self.result.published[path] = self.result.published.get(path, 0) + 1
        if path == "ego/state":
            self.link.publish_state(msg)
            return 0
        if path == "ego/route":
            self.link.publish_route(msg)
            return 0
        if path == "perception/objects":
            seq = self.link.publish_objects(msg)
            self.link.seq_map[seq] = rec.envelope.seq
            return seq
        return self._publisher(rec).put(msg, stamp=rec.envelope.stamp)

    def play_at_rate(self, messages: list[Recorded], rate: float) -> None:
        """Every message at its recorded receipt time, scaled by 1/``rate``."""
        if not messages:
            return
        start, first = time.monotonic(), messages[0].log_time
        for rec in messages:
            due = start + (rec.log_time - first) / 1e9 / rate
            time.sleep(max(0.0, due - time.monotonic()))
            self.put(rec)
            if rec.stream.path == "perception/objects":
                self.result.steps += 1

    def warm_up(self, ego: EgoState, *, first: float, until: float) -> None:
        """Ego standing at ``ego``'s pose with no objects, at 10 Hz of pipeline time from
        ``first`` on, until two answers whose decision is not fail-safe came back (the
        bridge's warm-up: samples put before Zenoh routed the services' subscriptions are
        lost, a service without every input answers fail-safe), at most 10 Hz of wall time;
        an error when that takes the pipeline past ``until`` or ``startup_timeout`` of wall
        time."""
        link, deadline = self.link, time.monotonic() + self.bridge.startup_timeout
        k, answered = 0, 0
        while answered < 2:
            stamp = first + 0.1 * k
            if time.monotonic() > deadline:
                raise RuntimeError(f"the pipeline gave no usable answer within {self.bridge.startup_timeout} s")
            if stamp >= until:
                raise RuntimeError(
                    f"the pipeline answered only fail-safe in the whole warm-up "
                    f"(pipeline time {first:.1f}-{until:.1f} s)"
                )
            sent = time.monotonic()
            link.publish_state(ego.model_copy(update={"stamp": stamp}))
            seq = link.publish_objects(ObjectList(stamp=stamp, objects=[]))
            answer = link.wait_answer(seq, WARMUP_WAIT)
            k += 1
            # the decision reaches the player on its own path, maybe after the FSM's answer
            if answer is not None and link.decision_kind(seq, WARMUP_WAIT) not in (None, "fail_safe"):
                answered += 1
            # 10 Hz of wall time too, as the bridge's warm-up: a service still loading its map
            # answers fail-safe at once, and must not make the frames run through their span
            time.sleep(max(0.0, WARMUP_PERIOD - (time.monotonic() - sent)))

    def play_lockstep(self, messages: list[Recorded], since: float) -> None:
        """The warm-up, ending more than ``WARMUP_RESTART_GAP`` before ``since``, then every
        recorded ObjectList from ``since`` on as one step answered before the next. Of what
        was recorded before ``since`` only the latest content of each latched stream goes out
        (before the warm-up)."""
        if not any(r.stream.path == "perception/objects" for r in messages):
            raise ValueError("lockstep needs perception/objects among the streams (each one is a step)")
        cut = next(i for i, r in enumerate(messages) if not r.stream.latched and r.envelope.stamp >= since)
        ego = next((r.envelope.message for r in messages[cut:] if r.stream.path == "ego/state"), None)
        if not isinstance(ego, EgoState):
            raise ValueError("lockstep needs ego/state among the streams (the warm-up's ego)")
        latest = {r.key: r for r in messages[:cut] if r.stream.latched}
        for rec in latest.values():
            self.put(rec)
        span = max(WARMUP_SPAN, self.bridge.startup_timeout)  # at 10 Hz: as long as the start-up may take
        until = since - WARMUP_RESTART_GAP
        self.warm_up(ego, first=max(0.0, until - span), until=until)
        for rec in messages[cut:]:
            seq = self.put(rec)
            if rec.stream.path != "perception/objects" or seq is None:
                continue
            self.result.steps += 1
            if self.link.wait_answer(seq, self.bridge.lockstep_timeout) is None:
                self.result.unanswered += 1

    def settle(self, stamps: set[float], timeout: float) -> bool:
        """Wait until a decision of every stamp in ``stamps`` came back (decisions and states
        travel on separate subscriptions), up to ``timeout`` [s]."""
        wanted = {round(s, 6) for s in stamps}

        def ready(answers: list[Answer]) -> bool:
            got = {round(a.source_stamp, 6) for a in answers if a.path == "decision/yield"}
            return wanted <= got

        return self.link.wait_answers(ready, timeout)

    def close(self) -> None:
        self.result.answers = list(self.link.collected)
        for node in self._nodes.values():
            node.close()
        self.link.close()
