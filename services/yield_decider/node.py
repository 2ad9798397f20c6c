"""The imperative shell of the yield decider: keeps the latest inputs, runs the core once per
PredictedObjects and publishes the decision; a monotonic watchdog publishes FailSafe when
predictions stop, so downstream sees fail-safe, never silence."""

import time
import traceback

from giveway.runtime import Node, RuntimeConfig
from giveway.runtime.sync import StampHistory, time_jump
from giveway.schemas import Envelope, same_map
from giveway.schemas.v1 import EgoRoute, EgoState, FailSafe, MapLanes, StopLines, YieldDecision
from giveway.schemas.v3 import PredictedObjects
from giveway.services.yield_decider import core
from giveway.services.yield_decider.inputs import DeciderInputs, DeciderState, missing_inputs
from giveway.services.yield_decider.params import DeciderParams

SERVICE = "yield_decider"
# [samples] ego states kept to pair predictions with the ego state of their instant: 6 s at
# 10 Hz, far above any perception latency
EGO_HISTORY = 64
PREDICTIONS = "prediction/objects"


class DeciderNode:
    def __init__(self, params: DeciderParams, runtime: RuntimeConfig | None = None) -> None:
        self.params = params
        self.node = Node(SERVICE, runtime)
        self.state = DeciderState()
        self.egos: StampHistory[EgoState] = StampHistory(EGO_HISTORY)
        self.route: EgoRoute | None = None
        self.stop_lines: StopLines | None = None
        self.lanes: MapLanes | None = None
        self.last_predictions: PredictedObjects | None = None
        self._retired: PredictedObjects | None = None
        self.last_prediction_at = time.monotonic()  # the watchdog counts from start-up
        self.last_failsafe_at = -float("inf")
        # a new map or route: settle it (Node.settle) after the next decision, which
        # builds the core's caches of it, so they are settled too
        self.unsettled = False
        self.pub = self.node.publisher("decision/yield")
        self.node.subscribe("ego/state", self._on_ego)
        self.node.subscribe("ego/route", self._on_route)
        self.node.subscribe("map/stop_lines", self._on_stop_lines)
        self.node.subscribe("map/lanes", self._on_lanes)
        self.node.subscribe(PREDICTIONS, self._on_predictions, latest_only=True)
        self.node.every(
            min(params.failsafe_period, params.prediction_timeout) / 2.0, self._watchdog
        )
        self.stale = {"ego/state", "ego/route", "map/stop_lines", "map/lanes", PREDICTIONS}
        self.node.diagnostics.set_stale(self.stale)

    def _on_ego(self, msg: EgoState, _: Envelope) -> None:
        self.egos.add(msg, time.monotonic())

    def _on_route(self, msg: EgoRoute, _: Envelope) -> None:
        # The route is latched and republished periodically: keep the object we have (the
        # core caches its frame by it) while the content is the same.
        if self.route is not None and self.route == msg:
            return
        self.route = msg
        self.unsettled = True
        self.node.log.info("route", waypoints=len(msg.waypoints), lanes=len(set(msg.lane_ids)))

    def _on_stop_lines(self, msg: StopLines, _: Envelope) -> None:
        # The map is republished periodically: keep the object we have (the core caches by it).
        if self.stop_lines is not None and same_map(self.stop_lines, msg):
            return
        self.stop_lines = msg
        self.unsettled = True
        self.node.log.info("stop_lines", map=msg.map_id, count=len(msg.stop_lines))

    def _on_lanes(self, msg: MapLanes, _: Envelope) -> None:
        if self.lanes is not None and same_map(self.lanes, msg):
            return
        self.lanes = msg
        self.unsettled = True
        self.node.log.info("lanes", map=msg.map_id, count=len(msg.lanes))

    def _on_predictions(self, msg: PredictedObjects, _: Envelope) -> None:
        # The previous predictions are freed once the decision is out: tearing down their
        # model tree costs 0.5 ms at 500 agents, kept off the answer's path.
        previous = self.last_predictions
        gap = time_jump(
            None if previous is None else previous.stamp, msg.stamp, self.params.restart_gap, rewinds=True
        )
        if gap is not None:
            # Pipeline time jumped: a hold or a pass-judge latch of another drive must not
            # decide this one (the same stop line id comes back in a simulator's next episode;
            # backwards: a source run again from t = 0, which the prediction admits only once
            # it has gone on in order). The memo of the latched inputs (route frame, map
            # index) belongs to those inputs, not to the drive: it is kept.
            self.state = DeciderState(memo=self.state.memo)
            self.node.diagnostics.count("restarts")
            self.node.log.info("restart", gap=round(gap, 3))
        self._retired, self.last_predictions = previous, msg
        self.last_prediction_at = time.monotonic()
        self._await_ego(msg.source_stamp)
        # the ego state of the objects' instant: with perception latency the objects are older
        # than the latest ego state, and which of the newer ones had arrived is scheduling
        ego = self.egos.at(msg.source_stamp)
        inputs = DeciderInputs(msg, ego, self.route, self.stop_lines, self.lanes)
        missing, _reason = missing_inputs(inputs, self.params, msg.stamp)
        self.stale = set(missing)
        self.node.diagnostics.set_stale(self.stale)
        try:
            decision, self.state = core.decide(inputs, self.state, self.params, msg.stamp)
        except Exception as exc:  # a bad route or map must give fail-safe, not silence
            self.node.reject(PREDICTIONS, f"decision failed: {type(exc).__name__}: {exc}")
            self.node.log.error("decide_failed", trace=traceback.format_exc(limit=5))
            decision = self._failsafe(
                f"decision failed: {type(exc).__name__}: {exc}"[:500], [], msg.stamp
            )
        self.pub.put(decision)
        self._retired = None
        self.node.diagnostics.count(f"decisions/{decision.decision.kind}")
        if self.unsettled and not self.stale:
            self.unsettled = False
            self.node.settle()

    def _await_ego(self, objects_stamp: float) -> None:
        """Decide on the ego state of the objects' instant, not on whichever arrived first.

        EgoState comes straight from localisation, the predictions a hop later, yet on a busy
        machine the ego state of the same instant can still be behind them; deciding on the
        previous one would make the decision depend on scheduling. The ego state is waited
        for (up to ``ego_sync_timeout``) when the latest is behind the objects and either
        recent in pipeline time (within ``max_ego_age``) or recently arrived (localisation
        is alive: the objects are the first of a jump in pipeline time, e.g. a simulator's
        next episode, and the old ego state would give FailSafe). One that is missing, or
        old and silent, is not waited for: it gives FailSafe at once.
        """

        if not self.egos.awaits(objects_stamp, self.params.max_ego_age, time.monotonic()):
            return
        if not self.node.wait_for(lambda: self.egos.reached(objects_stamp), self.params.ego_sync_timeout):
            self.node.diagnostics.count("ego_sync_timeout")
            ego = self.egos.latest
            self.node.log.warning(
                "ego_sync_timeout",
                objects_stamp=objects_stamp,
                ego_stamp=None if ego is None else ego.stamp,
                waited_s=self.params.ego_sync_timeout,
            )

    def _failsafe(self, reason: str, missing: list[str], stamp: float) -> YieldDecision:
        last = self.last_predictions
        return YieldDecision(
            stamp=max(stamp, 0.0),
            source_stamp=last.source_stamp if last is not None else 0.0,
            source_seq=last.source_seq if last is not None else 0,
            decision=FailSafe(reason=reason, missing_inputs=missing),
        )

    def _watchdog(self) -> None:
        now = time.monotonic()
        silent = now - self.last_prediction_at
        if (
            silent < self.params.prediction_timeout
            or now - self.last_failsafe_at < self.params.failsafe_period
        ):
            return
        self.last_failsafe_at = now
        # pipeline time is unknown without inputs: the last one seen plus the silence
        base = (
            self.last_predictions.stamp
            if self.last_predictions is not None
            else (self.egos.latest.stamp if self.egos.latest else 0.0)
        )
        self.stale.add(PREDICTIONS)
        self.node.diagnostics.set_stale(self.stale)
        self.pub.put(
            self._failsafe(f"no predictions for {silent:.1f} s", [PREDICTIONS], base + silent)
        )
        self.node.diagnostics.count("decisions/fail_safe")
        self.node.diagnostics.count("watchdog_failsafe")

    def run(self) -> None:
        self.node.run()

    def close(self) -> None:
        self.node.close()

