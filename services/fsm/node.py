"""The FSM's imperative shell: decisions and ego state in, BehaviorState out.

One BehaviorState right after each decision (a lockstep simulator waits for the one
carrying its decision's ``source_seq``) and a heartbeat at ``heartbeat_rate`` that
republishes the last outputs. The core's clock is pipeline time (input stamps); the
local monotonic clock only detects silence: no decision for ``decision_timeout`` makes
the heartbeat step the machine with a stale input, which stops ego at the last known
stop line or, without one, with a comfortable stop.
"""

import time

from giveway.runtime import Node, RuntimeConfig
from giveway.runtime.sync import Parking, PipelineTime, StampHistory
from giveway.schemas import Envelope
from giveway.schemas.v1 import BehaviorState, EgoState, YieldDecision
from giveway.services.fsm.machine import transition
from giveway.services.fsm.params import FsmParams
from giveway.services.fsm.types import Decision, FsmState, Inputs, Leader, Outputs

DECISION = "decision/yield"
EGO = "ego/state"
BEHAVIOR = "behavior/state"
# [samples] EgoStates kept to step a decision on the one of its instant: 6 s at 10 Hz
EGO_HISTORY = 64


def decision_from_message(msg: YieldDecision) -> Decision:
    d = msg.decision
    leader = (
        None
        if msg.leader is None
        else Leader(gap=msg.leader.gap, speed=msg.leader.speed, track_id=msg.leader.track_id)
    )
    if d.kind == "no_yield_area":
        return Decision(kind="no_yield_area", leader=leader)
    if d.kind == "fail_safe":
        return Decision(
            kind="fail_safe",
            stop_line=d.stop_line,
            stop_line_kind=None,
            distance_to_stop_line=d.distance_to_stop_line,
            reason=d.reason,
            leader=leader,
        )
    return Decision(
        kind=d.kind,
        stop_line=d.stop_line,
        stop_line_kind=d.stop_line_kind,
        distance_to_stop_line=d.distance_to_stop_line,
        reason=getattr(d, "reason", ""),
        yield_to=tuple(getattr(d, "yield_to", ())),
        leader=leader,
    )


def behavior_message(
    out: Outputs, stamp: float, source: tuple[float | None, int | None]
) -> BehaviorState:
    return BehaviorState(
        stamp=max(stamp, 0.0),
        state=out.state,
        target_speed=min(out.target_speed, 100.0),
        stop_distance=out.stop_distance,
        deceleration=min(out.deceleration, 30.0),
        since=max(out.since, 0.0),
        reason=out.reason,
        source_stamp=source[0],
        source_seq=source[1],
    )


class FsmNode:
    def __init__(self, params: FsmParams, runtime: RuntimeConfig | None = None) -> None:
        self.params = params
        self.node = Node("fsm", runtime)
        self.log = self.node.log
        self.state = FsmState()
        self.last: BehaviorState | None = None
        self.egos: StampHistory[EgoState] = StampHistory(EGO_HISTORY)
        self.decision_at: float | None = None  # monotonic arrival of the last decision
        self.started_at = time.monotonic()
        # Decisions are stepped at their own stamps (PipelineTime.step_at), never earlier
        # than the last one's. EgoState moves pipeline time too, and with perception latency
        # the EgoState of the next instant may or may not be in before a decision: stepping
        # at pipeline time made the machine's timers depend on which came first.
        self.time = PipelineTime(params.restart_gap, arrived_at=self.started_at)
        # a decision waiting for its EgoState
        self.parking: Parking[YieldDecision] = Parking(self.egos, params.ego_timeout)
        self._pub = self.node.publisher(BEHAVIOR)
        self.node.subscribe(EGO, self.on_ego)
        self.node.subscribe(DECISION, self.on_decision)
        self.node.every(1.0 / params.heartbeat_rate, self.on_tick)

    def _advance(self, stamp: float, mono: float, *, rewinds: bool = False) -> None:
        """Move pipeline time to ``stamp`` if it is later. A jump of more than restart_gap
        restarts the machine: forwards from any input, backwards (``rewinds``) from a
        decision only, which comes back in time only after the prediction has taken its
        source's restart (a single old EgoState must not restart the machine)."""
        gap = self.time.advance(stamp, mono, rewinds=rewinds)
        if gap is not None:
            # Pipeline time jumped: what the machine remembers (the speed command's ramp, the
            # stop line served, hold timers) belongs to another drive and would make this one
            # depend on how the last ended; the first input after start-up lands here too.
            self.state = FsmState()
            self.node.diagnostics.count("restarts")
            self.log.info("restart", gap=round(gap, 3))

    def _ego_speed(self, mono: float, instant: float | None = None) -> tuple[float | None, str]:
        """Ego's speed, of the EgoState of ``instant`` (a decision's source_stamp: with
        perception latency newer ones exist, and which had arrived is scheduling) or the
        latest; None with the reason when localisation is silent."""
        latest = self.egos.latest
        if latest is None:
            return None, "no EgoState received"
        age = mono - self.egos.arrived_at
        if age > self.params.ego_timeout:
            return None, f"EgoState stale ({age:.2f} s old)"
        ego = latest if instant is None else self.egos.at(instant)
        return (latest if ego is None else ego).speed, ""

    def on_ego(self, msg: EgoState, env: Envelope) -> None:
        mono = time.monotonic()
        self.egos.add(msg, mono)
        self._advance(msg.stamp, mono)
        paired = self.parking.paired(time.monotonic())
        if paired is not None:
            self._step_decision(paired)

    def on_decision(self, msg: YieldDecision, env: Envelope) -> None:
        """A decision is stepped with the EgoState of its instant (the objects' stamp): it
        comes three hops after the objects and the EgoState one, yet on a loaded machine the
        EgoState can still be later, and which arrived first must not change the step. So a
        decision ahead of a recent EgoState is parked until that arrives or, at the latest,
        for ``ego_sync_timeout``; a newer decision steps a parked one first (Parking)."""
        self.decision_at = time.monotonic()
        parked = self.parking.take()
        if parked is not None:
            self._step_unpaired(parked)
        if self.parking.park(msg, msg.source_stamp, time.monotonic()):
            self.node.after(self.params.ego_sync_timeout, lambda: self._expire(msg))
            return
        self._step_decision(msg)

    def _expire(self, msg: YieldDecision) -> None:
        if self.parking.expire(msg):
            self._step_unpaired(msg)

    def _step_unpaired(self, msg: YieldDecision) -> None:
        """Step a parked decision whose EgoState did not come, on the one there is."""
        self.node.diagnostics.count("ego_sync_timeout")
        self.log.warning(
            "ego_sync_timeout",
            source_stamp=msg.source_stamp,
            ego_stamp=None if self.egos.latest is None else self.egos.latest.stamp,
        )
        self._step_decision(msg)

    def _step_decision(self, msg: YieldDecision) -> None:
        mono = time.monotonic()
        # A decider that has had no predictions since it started (source_stamp 0, source_seq
        # 0) stamps its watchdog's FailSafe with its silence since start-up, not an instant of
        # this drive: it may move pipeline time on, never back, which would restart the
        # machine there and again at the next decision (a restarted decider's first answer).
        sourceless = msg.source_seq == 0 and msg.source_stamp == 0.0
        self._advance(msg.stamp, mono, rewinds=not sourceless)
        speed, why = self._ego_speed(mono, msg.source_stamp)
        if speed is None:
            self.node.diagnostics.count("fail_safe/ego")
        inputs = Inputs(decision=decision_from_message(msg), ego_speed=speed, stale_reason=why)
        self._step(inputs, self.time.step_at(msg.stamp), (msg.source_stamp, msg.source_seq))
        self.node.diagnostics.count("steps/decision")

    def on_tick(self) -> None:
        mono = time.monotonic()
        speed, ego_why = self._ego_speed(mono)
        since = self.decision_at if self.decision_at is not None else self.started_at
        silent = mono - since
        stale = {EGO} if speed is None else set()
        if silent > self.params.decision_timeout:
            stale.add(DECISION)
        self.node.diagnostics.set_stale(stale)
        if DECISION not in stale:
            if self.last is not None:
                self._pub.put(self.last)
            return
        why = (
            "no decision received"
            if self.decision_at is None
            else f"stale decision (none for {silent:.2f} s)"
        )
        if speed is None:
            why = f"{why}; {ego_why}"
        self.node.diagnostics.count("fail_safe/stale_decision")
        # Silence stops pipeline time too: run it on by the monotonic clock so the stop advances.
        now = self.time.run_on(mono)
        self._step(Inputs(decision=None, ego_speed=speed, stale_reason=why), now, (None, None))

    def _step(self, inputs: Inputs, now: float, source: tuple[float | None, int | None]) -> None:
        before = self.state.name
        self.state, out = transition(self.state, inputs, self.params, now)
        if out.state != before:
            self.node.diagnostics.count("state_changes")
            self.log.info("state", old=before, new=out.state, reason=out.reason)
        self.last = behavior_message(out, self.state.stamp or 0.0, source)
        self._pub.put(self.last)

    def run(self) -> None:
        self.node.run()
