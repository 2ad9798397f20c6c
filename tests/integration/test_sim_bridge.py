"""The bridge process over real Zenoh against a stand-in pipeline in the test (the real one is in test_sim_pipeline)."""

import json
import re
import threading
from pathlib import Path

import pytest
from conftest import wait_until

from giveway.runtime.config import RuntimeConfig
from giveway.runtime.node import Node
from giveway.schemas.v1 import (
    BehaviorState,
    EgoRoute,
    EgoState,
    NoYieldArea,
    ObjectList,
    StopLines,
    YieldDecision,
)


class StandIn:
    """Answers ObjectLists like decider + FSM that never yield: a NoYieldArea decision and Forward.

    ``answer_limit`` answers only the first that many (then the pipeline falls silent).
    """

    def __init__(self, endpoint: str, answer_limit: int | None = None) -> None:
        self.node = Node("fsm", RuntimeConfig(connect=[endpoint]))
        self.routes: list[EgoRoute] = []
        self.states: list[EgoState] = []
        self.objects: list[ObjectList] = []
        self.lock = threading.Lock()
        self.answer_limit = answer_limit
        self.answered = 0
        self.node.publisher("map/stop_lines").put(
            StopLines(map_id="x", content_hash="00000000", stop_lines=[])
        )
        self.pub = self.node.publisher("behavior/state")
        self.decisions = self.node.publisher("decision/yield")
        self.node.subscribe("ego/route", lambda m, e: self._keep(self.routes, m))
        self.node.subscribe("ego/state", lambda m, e: self._keep(self.states, m))
        self.node.subscribe("perception/objects", self._on_objects)

    def _keep(self, bucket, msg) -> None:
        with self.lock:
            bucket.append(msg)

    def _on_objects(self, msg: ObjectList, env) -> None:
        self._keep(self.objects, msg)
        if self.answer_limit is not None and self.answered >= self.answer_limit:
            return
        self.answered += 1
        self.decisions.put(
            YieldDecision(
                stamp=msg.stamp,
                source_stamp=msg.stamp,
                source_seq=env.seq,
                decision=NoYieldArea(horizon=200.0),
            )
        )
        self.pub.put(
            BehaviorState(
                stamp=msg.stamp,
                state="Forward",
                target_speed=10.0,
                since=0.0,
                reason="stand-in",
                source_stamp=msg.stamp,
                source_seq=env.seq,
            )
        )


@pytest.mark.slow
def test_bridge_publishes_route_state_objects_and_follows_the_answers(
    router, processes, tmp_path: Path
):
    stand_in = StandIn(router)
    try:
        out = tmp_path / "v.json"
        proc = processes.giveway(
            "bridge",
            "--scenario",
            "t_junction",
            "--connect",
            router,
            "--json",
            str(out),
            "--quiet",
            name="bridge",
        )
        assert proc.wait(timeout=120) == 0, processes.log_of(proc)
        verdict = json.loads(out.read_text())["verdict"]
        assert verdict["stale_steps"] == 0 and verdict["note"] == ""
        assert verdict["time_through_s"] is not None
        with stand_in.lock:
            route = stand_in.routes[0]
            assert route.lane_ids[0] == "SC_0" and route.lane_ids[-1] == "CW_0"
            assert any(lid.startswith(":C_") for lid in route.lane_ids)
            # sent once, as the route never changed (the latched publisher may have put the
            # same message again, stamp and all, on its republish timer)
            assert len({r.model_dump_json() for r in stand_in.routes}) == 1, stand_in.routes
            stamps = [s.stamp for s in stand_in.states]
            assert stamps == sorted(stamps) and stamps[-1] - stamps[-2] == pytest.approx(0.1)
            episode = [o for o in stand_in.objects if o.objects]  # warm-up frames carry no objects
            assert (
                len(episode) >= verdict["steps"] - 5
                and len(stand_in.objects) > verdict["steps"] + 20
            )
            assert stand_in.states[0].dimensions.length == 4.6  # from ego's SUMO vehicle type
    finally:
        stand_in.node.close()


@pytest.mark.slow
def test_a_silent_pipeline_counts_stale_steps_and_ego_brakes(router, processes, tmp_path: Path):
    stand_in = StandIn(router, answer_limit=40)
    try:
        out = tmp_path / "v.json"
        proc = processes.giveway(
            "bridge",
            "--scenario",
            "crossroads",
            "--connect",
            router,
            "--json",
            str(out),
            "--quiet",
            "--set",
            # short, so the silent steps pass quickly, but above what a busy 2-core machine
            # takes to answer a warm-up frame (20 ms is not: the bridge reports "stopped
            # answering during the warm-up")
            "bridge.lockstep_timeout=0.1",
            "--set",
            "bridge.startup_timeout=0.5",
            "--set",
            "bridge.max_episode_s=4",
            name="bridge",
        )
        assert proc.wait(timeout=120) == 0, processes.log_of(proc)
        verdict = json.loads(out.read_text())["verdict"]
        # the warm-up used at least 22 answers (more when one came after its 0.2 s wait); the
        # first steps of the episode got the rest, at most 18, so every later step is stale
        # (an answer slower than the lockstep timeout on a busy machine is stale too)
        assert verdict["steps"] > 30
        assert verdict["steps"] - (40 - 22) <= verdict["stale_steps"] <= verdict["steps"]
        assert verdict["note"] == "episode limit reached" and not verdict["success"]
        # the bridge says where the unanswered step got to: no decision came back, and no
        # prediction service is behind it (describe_hops' unit test checks the counters)
        log = processes.log_of(proc)
        assert re.search(r"stale_step .*decision for seq [0-9]+: none; prediction: no diagnostics", log), log[-2000:]
        assert wait_until(lambda: len(stand_in.states) > 30)
        with stand_in.lock:
            speeds = [s.speed for s in stand_in.states]
        assert (
            speeds[-1] < speeds[0] - 5.0
        )  # it braked from its departure speed while nobody answered
    finally:
        stand_in.node.close()


@pytest.mark.slow
def test_realtime_clock_steps_at_10_hz_with_the_latest_answer(router, processes, tmp_path: Path):
    stand_in = StandIn(router)
    try:
        out = tmp_path / "v.json"
        proc = processes.giveway(
            "bridge",
            "--scenario",
            "on_ramp",
            "--clock",
            "realtime",
            "--connect",
            router,
            "--json",
            str(out),
            "--quiet",
            "--noise",
            "mild",
            "--set",
            "bridge.max_episode_s=3",
            name="bridge",
        )
        assert proc.wait(timeout=120) == 0, processes.log_of(proc)
        verdict = json.loads(out.read_text())["verdict"]
        assert verdict["note"] == "episode limit reached" and verdict["steps"] in (30, 31)
        assert verdict["stale_steps"] <= 3
        with stand_in.lock:
            # mild noise has a 0.1 s latency: the episode's first step publishes no objects
            assert len(stand_in.objects) == len(stand_in.states) - 1
    finally:
        stand_in.node.close()
