"""The bridge's side of the bus: publish ego state, route and objects; receive the FSM's answer."""

import threading
import time
from collections.abc import Callable

from giveway.runtime.config import RuntimeConfig
from giveway.runtime.node import Node
from giveway.schemas import Envelope
from giveway.schemas.v1 import (
    BehaviorState,
    Diagnostics,
    EgoRoute,
    EgoState,
    ObjectList,
    StopLines,
    YieldDecision,
)

SERVICE = "sim_bridge"
# The hops of one lockstep step, and the counters of each that tell where a step went:
# what came in, was skipped or rejected, waited too long for ego, and went out.
HOPS = ("prediction", "yield_decider", "fsm")
HOP_COUNTERS = ("received/", "skipped/", "rejected/", "published/", "ego_sync_timeout", "restarts")


def describe_hops(seq: int, decision_kind: str | None, diagnostics: dict[str, Diagnostics]) -> str:
    """Whether the decision of the step that published ObjectList ``seq`` came back, and each
    hop's stream counters from its latest Diagnostics (at most a diagnostics period old), so
    a step the pipeline never answered shows which hop kept it."""
    parts = [f"decision for seq {seq}: {decision_kind or 'none'}"]
    for service in HOPS:
        diag = diagnostics.get(service)
        if diag is None:
            parts.append(f"{service}: no diagnostics")
            continue
        counters = " ".join(
            f"{name}={n}" for name, n in sorted(diag.counters.items()) if name.startswith(HOP_COUNTERS)
        )
        parts.append(f"{service} at {diag.stamp:.1f}: {counters}")
    return "; ".join(parts)


class PipelineLink:
    """One Zenoh node for a whole run (many episodes): sequence numbers keep rising across them."""

    def __init__(
        self, runtime: RuntimeConfig, on_decision: Callable[[YieldDecision], None] | None = None
    ) -> None:
        self.node = Node(SERVICE, runtime)
        self._cond = threading.Condition()
        self._answers: dict[int, BehaviorState] = {}
        self.latest: BehaviorState | None = None
        self.latest_at = -1.0  # monotonic time of the latest answer
        self.stop_lines: StopLines | None = None
        self.decision_kinds: dict[int, str] = {}  # source_seq -> decision kind, for the warm-up
        self._on_decision = on_decision
        self._diagnostics: dict[str, Diagnostics] = {}
        self.newest_stamp: float | None = None  # the pipeline's latest time on its outputs
        self._state_pub = self.node.publisher("ego/state")
        self._route_pub = self.node.publisher("ego/route")
        self._objects_pub = self.node.publisher("perception/objects")
        self.node.subscribe("behavior/state", self._on_behavior)
        self.node.subscribe("decision/yield", self._on_yield, ordered=False)
        self.node.subscribe("map/stop_lines", self._on_stop_lines, ordered=False)
        self.node.subscribe_diagnostics(self._on_diagnostics)

    def _on_behavior(self, msg: BehaviorState, env: Envelope) -> None:
        with self._cond:
            self.latest, self.latest_at = msg, time.monotonic()
            self.newest_stamp = max(msg.stamp, self.newest_stamp or 0.0)
            if msg.source_seq is not None:
                self._answers[msg.source_seq] = msg
                if len(self._answers) > 256:
                    for k in sorted(self._answers)[:-64]:
                        del self._answers[k]
            self._cond.notify_all()

    def _on_yield(self, msg: YieldDecision, env: Envelope) -> None:
        with self._cond:
            self.decision_kinds[msg.source_seq] = msg.decision.kind
            if len(self.decision_kinds) > 256:
                for k in sorted(self.decision_kinds)[:-64]:
                    del self.decision_kinds[k]
            self._cond.notify_all()
        if self._on_decision is not None:
            self._on_decision(msg)

    def _on_stop_lines(self, msg: StopLines, env: Envelope) -> None:
        with self._cond:
            self.stop_lines = msg
            self._cond.notify_all()

    def _on_diagnostics(self, msg: Diagnostics, env: Envelope) -> None:
        with self._cond:
            self._diagnostics[msg.service] = msg

    def hop_report(self, seq: int) -> str:
        """Where the step that published ObjectList ``seq`` got to (``describe_hops``)."""
        with self._cond:
            return describe_hops(seq, self.decision_kinds.get(seq), dict(self._diagnostics))

    def publish_state(self, state: EgoState) -> None:
        self._state_pub.put(state)

    def publish_route(self, route: EgoRoute) -> None:
        self._route_pub.put(route)

    def publish_objects(self, objects: ObjectList) -> int:
        return self._objects_pub.put(objects)

    def wait_answer(self, seq: int | set[int], timeout: float) -> BehaviorState | None:
        """The BehaviorState answering ``seq`` (or one of a set), or None after ``timeout`` [s]."""
        wanted = {seq} if isinstance(seq, int) else seq
        deadline = time.monotonic() + timeout
        with self._cond:
            while not (hit := wanted & self._answers.keys()):
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            return self._answers.pop(min(hit))

    def decision_kind(self, seq: int, timeout: float) -> str | None:
        """The kind of the decision on ObjectList ``seq``: it reaches this node on its own
        path, maybe after the FSM's answer to it. None after ``timeout`` [s]."""
        with self._cond:
            self._cond.wait_for(lambda: seq in self.decision_kinds, timeout)
            return self.decision_kinds.get(seq)

    def pipeline_time(self, timeout: float) -> float | None:
        """The pipeline's time on its latest output (the FSM's heartbeat stamps its state,
        at least once per ``decision_timeout`` even without inputs), waiting up to ``timeout``
        [s] for one; None when no FSM answers."""
        with self._cond:
            self._cond.wait_for(lambda: self.newest_stamp is not None, timeout)
            return self.newest_stamp

    def wait_map(self, lane_ids: set[str], timeout: float) -> bool:
        """Wait for stop lines of this network (a restarted map service may still be loading)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                sl = self.stop_lines
                if sl is not None and all(s.lane in lane_ids for s in sl.stop_lines):
                    return True
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.5))

    def forget_map(self) -> None:
        with self._cond:
            self.stop_lines = None

    def close(self) -> None:
        self.node.close()
