"""The yield decider node over real Zenoh: a real router, a real `giveway decider serve`
process, inputs published from this test with giveway.runtime.Node publishers."""

import threading

import msgpack
import numpy as np
import pytest
from conftest import wait_until

from giveway.runtime import Node, RuntimeConfig
from giveway.schemas import STREAMS, encode, samples, v2, v3
from giveway.schemas.v1 import Diagnostics, EgoState, YieldDecision
from giveway.schemas.v1.common import MAX_AGENTS
from giveway.schemas.v2 import MapRef
from giveway.testing import decider_scenes as scenes

SERVICE = "yield_decider"


class Harness:
    """Publishes the decider's inputs and records its decisions and Diagnostics."""

    def __init__(self, router: str) -> None:
        self.node = Node("decider_test", RuntimeConfig(connect=[router]))
        self.pubs = {
            path: self.node.publisher(path)
            for path in (
                "map/lanes",
                "map/stop_lines",
                "ego/route",
                "ego/state",
                "prediction/objects",
            )
        }
        self.lock = threading.Lock()
        self.decisions: list[YieldDecision] = []
        self.diagnostics: list[Diagnostics] = []
        self.alive = threading.Event()
        self.node.subscribe("decision/yield", self._on_decision)
        self.node.subscribe_diagnostics(self._on_diag)
        self.node.watch_liveliness(
            lambda name, up: self.alive.set() if name == SERVICE and up else None
        )
        self.scene = scenes.figure4()

    def _on_decision(self, msg: YieldDecision, _env) -> None:
        with self.lock:
            self.decisions.append(msg)

    def _on_diag(self, msg: Diagnostics, _env) -> None:
        if msg.service == SERVICE:
            with self.lock:
                self.diagnostics.append(msg)

    def publish_map_and_route(self) -> None:
        inputs = self.scene.inputs()
        self.pubs["map/lanes"].put(inputs.lanes)
        self.pubs["map/stop_lines"].put(inputs.stop_lines)
        self.pubs["ego/route"].put(inputs.route)

    def publish_cycle(
        self, stamp: float, ego_stamp: float | None = None, *, ego: bool = True
    ) -> None:
        inputs = self.scene.inputs(stamp)
        if ego:
            self.pubs["ego/state"].put(
                inputs.ego.model_copy(update={"stamp": stamp if ego_stamp is None else ego_stamp})
            )
        self.pubs["prediction/objects"].put(inputs.predictions)

    def decision_at(self, stamp: float) -> YieldDecision | None:
        with self.lock:
            return next((d for d in reversed(self.decisions) if d.stamp == stamp), None)

    def until_decision(
        self, stamp: float, publish, accept=lambda d: True, timeout: float = 15.0
    ) -> YieldDecision:
        """Publish (again) until an accepted decision for ``stamp`` arrives: the first samples
        after discovery, and latched inputs, may still be on their way."""
        got: list[YieldDecision] = []

        def ready() -> bool:
            d = self.decision_at(stamp)
            if d is not None and accept(d):
                got.append(d)
                return True
            publish()
            return False

        assert wait_until(ready, timeout=timeout, interval=0.3), (
            f"no decision for stamp {stamp}: {self.decisions[-3:]}"
        )
        return got[0]

    def last_diag(self) -> Diagnostics | None:
        with self.lock:
            return self.diagnostics[-1] if self.diagnostics else None

    def next_diag(self) -> Diagnostics:
        """The next Diagnostics to arrive: it tells what happened before it was published."""
        with self.lock:
            n = len(self.diagnostics)
        assert wait_until(lambda: len(self.diagnostics) > n, timeout=5), "no Diagnostics for 5 s"
        with self.lock:
            return self.diagnostics[n]

    def close(self) -> None:
        self.node.close()


@pytest.fixture
def decider(processes, router):
    proc = processes.giveway(
        "decider",
        "serve",
        "--connect",
        router,
        "--set",
        "prediction_timeout=1.0",
        "--set",
        "failsafe_period=0.5",
        # predictions wait ego_sync_timeout for their late ego state, and wait at all only
        # while ego states arrived within max_ego_age: both above a loaded machine's delays
        # between two messages (the defaults, 0.1 and 0.5 s, are a car's); 3 s old is stale
        "--set",
        "ego_sync_timeout=0.5",
        "--set",
        "max_ego_age=2.0",
        name="decider",
    )
    h = Harness(router)
    assert h.alive.wait(20.0), processes.log_of(proc)
    yield proc, h
    h.close()
    assert proc.poll() is None, processes.log_of(proc)  # it kept running through everything


def test_missing_then_valid_then_stale_inputs(decider) -> None:
    proc, h = decider
    # predictions alone: fail safe, naming what is missing
    d = h.until_decision(100.0, lambda: h.publish_cycle(100.0, ego=False))
    assert d.decision.kind == "fail_safe"
    assert {"ego/state", "ego/route", "map/stop_lines", "map/lanes"} <= set(
        d.decision.missing_inputs
    )
    assert wait_until(
        lambda: h.last_diag() is not None and "ego/route" in h.last_diag().stale_inputs, timeout=5
    )

    # everything valid: the paper's Figure 4, yield to A3, stamps copied from the predictions
    h.publish_map_and_route()
    stamp = 101.0
    d = h.until_decision(
        stamp, lambda: h.publish_cycle(stamp), lambda d: d.decision.kind != "fail_safe"
    )
    assert d.decision.kind == "yield" and d.decision.yield_to == [3]
    assert d.source_stamp == stamp and d.source_seq == 7
    assert d.leader is not None and d.leader.track_id == 2
    assert YieldDecision.model_validate(d.model_dump()) == d

    # an ego state 3 s older than the predictions is stale: fail safe, never clear
    d = h.until_decision(110.0, lambda: h.publish_cycle(110.0, ego_stamp=107.0))
    assert d.decision.kind == "fail_safe" and d.decision.missing_inputs == ["ego/state"]
    assert "ego state" in d.decision.reason
    assert wait_until(
        lambda: h.last_diag() is not None and h.last_diag().stale_inputs == ["ego/state"], timeout=5
    )


def test_predictions_made_without_the_deciders_map_fail_safe(decider) -> None:
    proc, h = decider
    h.publish_map_and_route()
    # a prediction without a map predicts every agent off-lane, at constant velocity: deciding
    # on that would find no conflict and say clear
    for k, (ref, why) in enumerate(
        [
            (None, "the predictions were made without a map"),
            (MapRef(map_id="scenes", content_hash="ffffffffffff"), "made on map scenes/ffffffffffff"),
        ]
    ):
        stamp = 120.0 + k

        def publish(stamp=stamp, ref=ref) -> None:
            inputs = h.scene.inputs(stamp)
            h.pubs["ego/state"].put(inputs.ego)
            h.pubs["prediction/objects"].put(inputs.predictions.model_copy(update={"map": ref}))

        # the latched map and route may still be on their way: until they are in, the
        # fail-safe names them
        d = h.until_decision(
            stamp,
            publish,
            lambda d: d.decision.kind != "fail_safe" or d.decision.missing_inputs == ["prediction/objects"],
        )
        assert d.decision.kind == "fail_safe", d.decision
        assert d.decision.missing_inputs == ["prediction/objects"]
        assert why in d.decision.reason
    # the same predictions on the decider's map: the paper's Figure 4 again
    d = h.until_decision(130.0, lambda: h.publish_cycle(130.0), lambda d: d.decision.kind != "fail_safe")
    assert d.decision.kind == "yield" and d.decision.yield_to == [3]


def test_malformed_and_wrong_version_inputs_are_rejected_and_silence_fails_safe(decider) -> None:
    proc, h = decider
    key = h.node.keys.stream(STREAMS["prediction/objects"])
    predictions = h.scene.inputs().predictions
    env = msgpack.unpackb(encode(predictions, seq=1, source="decider_test"), raw=False)
    env["version"] = [9, 0]
    wrong_version = msgpack.packb(env, use_bin_type=True)
    # a v2 producer's message on the v3 key
    v2_on_v3 = encode(samples.versioned_samples()["PredictedObjects", 2], seq=2, source="decider_test")
    wrong_schema = encode(h.scene.inputs().route, seq=1, source="decider_test")
    env = msgpack.unpackb(encode(predictions, seq=3, source="decider_test"), raw=False)
    points = np.frombuffer(env["payload"]["points"], dtype="<f8").copy()
    points[7] = np.nan
    env["payload"]["points"] = points.tobytes()
    nan = msgpack.packb(env, use_bin_type=True)
    env["payload"]["points"] = points.tobytes()[:-3]
    ragged = msgpack.packb(env, use_bin_type=True)
    env = msgpack.unpackb(encode(predictions, seq=4, source="decider_test"), raw=False)
    payload, copies = env["payload"], MAX_AGENTS // len(predictions.track_ids) + 1
    for name in ("track_ids", "states", "lane_counts", "mode_counts", "probabilities", "mode_lane_counts",
                 "point_counts", "points"):
        payload[name] = payload[name] * copies
    for name in ("object_classes", "turn_signals", "lane_ids", "kinds", "mode_lane_ids"):
        payload[name] = payload[name] * copies
    crowd = msgpack.packb(env, use_bin_type=True)

    def send_bad() -> None:
        for data in (b"\x00 not an envelope", wrong_version, v2_on_v3, nan, ragged, crowd):
            h.node.session.put(key, data)
        h.node.session.put(h.node.keys.stream(STREAMS["ego/state"]), wrong_schema)

    needles = (
        "msgpack",
        "major version 9",
        "major version 2 of PredictedObjects",
        "points[1] (mode 0, row 1): y = nan is not a finite number",
        "not a whole number of 40-byte rows",
        str(MAX_AGENTS),
    )

    def rejected() -> bool:
        diag = h.last_diag()
        reasons = " | ".join(r.reason for r in diag.rejections) if diag is not None else ""
        if diag is None or not all(n in reasons for n in needles):
            send_bad()
            return False
        counters = diag.counters
        return counters.get("rejected/prediction/objects", 0) >= 6 and counters.get("rejected/ego/state", 0) >= 1

    assert wait_until(rejected, timeout=10), h.last_diag()
    # no valid predictions at all: the watchdog publishes FailSafe, not silence
    assert wait_until(
        lambda: any("no predictions for" in getattr(d.decision, "reason", "") for d in h.decisions),
        timeout=10,
    )
    fs = next(d for d in h.decisions if "no predictions for" in getattr(d.decision, "reason", ""))
    assert fs.decision.kind == "fail_safe" and fs.decision.missing_inputs == ["prediction/objects"]
    assert wait_until(
        lambda: "prediction/objects" in (h.last_diag().stale_inputs if h.last_diag() else []),
        timeout=5,
    )

    # and the node still decides once valid inputs come
    h.publish_map_and_route()
    d = h.until_decision(
        120.0, lambda: h.publish_cycle(120.0), lambda d: d.decision.kind != "fail_safe"
    )
    assert d.decision.kind == "yield" and d.decision.yield_to == [3]


def moved_on(ego: EgoState, stamp: float, metres: float) -> EgoState:
    """``ego`` stamped ``stamp`` and ``metres`` further along its heading."""
    pose = ego.pose
    ahead = {"x": pose.x + metres * np.cos(pose.yaw), "y": pose.y + metres * np.sin(pose.yaw)}
    return ego.model_copy(update={"stamp": stamp, "pose": pose.model_copy(update=ahead)})


def test_predictions_ahead_of_their_ego_state_are_decided_on_that_ego_state(decider) -> None:
    proc, h = decider
    h.publish_map_and_route()
    d0 = h.until_decision(
        101.0, lambda: h.publish_cycle(101.0), lambda d: d.decision.kind != "fail_safe"
    )
    # The predictions of 101.1 s overtake the ego state of 101.1 s, which is 3 m further on:
    # the decision measures the line from the late ego state, not from the one of 101.0 s.
    # Published from one session, the two arrive in this order.
    inputs = h.scene.inputs(101.1)
    h.pubs["prediction/objects"].put(inputs.predictions)
    h.pubs["ego/state"].put(moved_on(inputs.ego, 101.1, 3.0))
    assert wait_until(lambda: h.decision_at(101.1) is not None, timeout=5)
    d1 = h.decision_at(101.1)
    assert d1.decision.distance_to_stop_line == pytest.approx(
        d0.decision.distance_to_stop_line - 3.0, abs=0.05
    ), (d0, d1)
    # predictions whose ego state never comes are decided after ego_sync_timeout on the latest
    h.pubs["prediction/objects"].put(h.scene.inputs(101.2).predictions)
    assert wait_until(lambda: h.decision_at(101.2) is not None, timeout=5)
    d2 = h.decision_at(101.2)
    assert d2.decision.kind != "fail_safe"
    assert d2.decision.distance_to_stop_line == pytest.approx(d1.decision.distance_to_stop_line)
    assert wait_until(
        lambda: (d := h.last_diag()) is not None and d.counters.get("ego_sync_timeout", 0) >= 1,
        timeout=5,
    ), h.last_diag()


def test_predictions_behind_the_latest_ego_state_are_decided_on_the_one_of_their_instant(decider) -> None:
    proc, h = decider
    h.publish_map_and_route()
    d0 = h.until_decision(
        101.0, lambda: h.publish_cycle(101.0), lambda d: d.decision.kind != "fail_safe"
    )
    # Perception latency: the ego state of 101.1 s (3 m further on) is in before the
    # predictions of the objects seen at 101.0 s. They are decided on ego's pose at 101.0 s;
    # on the latest one the line would be 3 m nearer (and which one had arrived is scheduling).
    # Published from one session, the ego state arrives first.
    h.pubs["ego/state"].put(moved_on(h.scene.inputs(101.1).ego, 101.1, 3.0))
    late = h.scene.inputs(101.0).predictions.model_copy(update={"stamp": 101.05})
    h.pubs["prediction/objects"].put(late)
    assert wait_until(lambda: h.decision_at(101.05) is not None, timeout=5)
    d1 = h.decision_at(101.05)
    assert d1.decision.distance_to_stop_line == pytest.approx(
        d0.decision.distance_to_stop_line, abs=0.05
    ), (d0, d1)


def test_predictions_after_a_jump_in_pipeline_time_wait_for_their_ego_state(decider) -> None:
    proc, h = decider
    h.publish_map_and_route()
    h.until_decision(101.0, lambda: h.publish_cycle(101.0), lambda d: d.decision.kind != "fail_safe")
    # A simulator's next episode: its first predictions overtake its first ego state. The
    # ego state there is 19 s old in pipeline time, but localisation is alive (it arrived
    # just now): decided on the ego state of 120 s, not FailSafe on the one of 101 s.
    inputs = h.scene.inputs(120.0)
    h.pubs["prediction/objects"].put(inputs.predictions)
    h.pubs["ego/state"].put(inputs.ego.model_copy(update={"stamp": 120.0}))
    assert wait_until(lambda: h.decision_at(120.0) is not None, timeout=5)
    d = h.decision_at(120.0)
    assert d.decision.kind == "yield" and d.decision.yield_to == [3], d.decision.reason
    # decided when its ego state arrived, not at the timeout: so says a Diagnostics sent after it
    assert (x := h.next_diag()) is None or x.counters.get("ego_sync_timeout", 0) == 0, x


@pytest.mark.parametrize("later", [120.0, 80.0], ids=["forwards", "backwards"])
def test_a_jump_in_pipeline_time_restarts_the_decisions_memory(decider, later: float) -> None:
    """A jump of pipeline time is a new drive, forwards (a simulator's next episode at the
    same line) and backwards (a source run again from an earlier time, which the prediction
    admits only once it goes on in order): the pass-judge latch of before must go."""
    proc, h = decider
    h.publish_map_and_route()

    def publish(stamp: float, speed: float, agents: bool) -> None:
        inputs = h.scene.inputs(stamp)
        h.pubs["ego/state"].put(inputs.ego.model_copy(update={"stamp": stamp, "speed": speed}))
        preds = inputs.predictions
        empty = v2.PredictedObjects(stamp=stamp, source_stamp=stamp, source_seq=7, objects=[], map=preds.map)
        h.pubs["prediction/objects"].put(preds if agents else v3.from_v2(empty))

    # 12 m/s this close to the line, nothing in sight: past the pass-judge line, latched. Not
    # right after a fail-safe decision (the first cycles may come before the map or the
    # route): so one cycle before, until every input is in.
    h.until_decision(100.9, lambda: publish(100.9, 12.0, False), lambda d: d.decision.kind != "fail_safe")
    d = h.until_decision(
        101.0, lambda: publish(101.0, 12.0, False), lambda d: d.decision.kind != "fail_safe"
    )
    assert d.decision.kind == "committed", d
    # ~20 s later or earlier ego comes at 4 m/s with A3 on its way: a latch carried over
    # would let ego go ("committed"); restarted, it yields.
    d = h.until_decision(later, lambda: publish(later, 4.0, True))
    assert d.decision.kind == "yield" and d.decision.yield_to == [3], d.decision.reason
    assert wait_until(
        lambda: (x := h.last_diag()) is not None and x.counters.get("restarts", 0) >= 1, timeout=5
    ), h.last_diag()
    assert proc.poll() is None
