"""The fsm node as a real process over real Zenoh: what it publishes for valid,
missing, stale, malformed and wrong-version inputs."""

import threading
import time

import msgpack
import pytest
from conftest import wait_until

from giveway.runtime import Node, RuntimeConfig
from giveway.schemas import encode
from giveway.schemas.registry import STREAMS
from giveway.schemas.v1 import (
    BehaviorState,
    Clear,
    Diagnostics,
    Dimensions,
    EgoState,
    FailSafe,
    Pose,
    Yield,
    YieldDecision,
)


class Client:
    """Publishes the FSM's inputs and records what it publishes."""

    def __init__(self, router: str) -> None:
        self.node = Node("fsm_test", RuntimeConfig(connect=[router]))
        self.lock = threading.Lock()
        self.states: list[BehaviorState] = []
        self.diags: list[Diagnostics] = []
        self.ego_pub = self.node.publisher("ego/state")
        self.decision_pub = self.node.publisher("decision/yield")
        self.node.subscribe("behavior/state", self._on_state)
        self.node.subscribe_diagnostics(self._on_diag)
        self.t = 100.0

    def _on_state(self, msg: BehaviorState, _env: object) -> None:
        with self.lock:
            self.states.append(msg)

    def _on_diag(self, msg: Diagnostics, _env: object) -> None:
        if msg.service == "fsm":
            with self.lock:
                self.diags.append(msg)

    def ego(self, speed: float = 0.0) -> None:
        self.ego_pub.put(
            EgoState(
                stamp=self.t,
                pose=Pose(x=0, y=0, yaw=0),
                speed=speed,
                dimensions=Dimensions(length=4.5, width=1.8),
            )
        )

    def decide(self, variant: object, seq: int) -> None:
        self.decision_pub.put(
            YieldDecision(
                stamp=self.t, source_stamp=self.t - 0.05, source_seq=seq, decision=variant
            )
        )

    def raw_decision(self, data: bytes) -> None:
        self.node.session.put(self.node.keys.stream(STREAMS["decision/yield"]), data)

    def cycle(self, variant: object, seq: int, speed: float = 0.0) -> None:
        self.t = round(self.t + 0.1, 6)
        self.ego(speed)
        self.decide(variant, seq)

    def clear_from(self, source_stamp: float, seq: int, line: str, distance: float, stamp: float | None = None) -> None:
        """A Clear decision on the objects of ``source_stamp`` (stamped ``stamp``, default the same)."""
        clear = Clear(stop_line=line, distance_to_stop_line=distance)
        stamp = source_stamp if stamp is None else stamp
        self.decision_pub.put(YieldDecision(stamp=stamp, source_stamp=source_stamp, source_seq=seq, decision=clear))

    def answer(self, seq: int) -> BehaviorState:
        """The BehaviorState answering decision ``seq``, once it came."""
        assert wait_until(lambda: bool(self.with_seq(seq)), timeout=5), seq
        return self.with_seq(seq)[0]

    def drive_to_forward(self, line: str, distance: float) -> None:
        """Leave the start-up fail-safe stop: clear decisions 1-10 for longer than clear_hold."""
        for seq in range(1, 11):
            self.cycle(Clear(stop_line=line, distance_to_stop_line=distance), seq, speed=0.0)
            self.answer(seq)
        assert wait_until(
            lambda: bool(self.with_seq(10)) and self.with_seq(10)[0].state == "Forward", timeout=5
        )

    def next_state(self) -> None:
        """Wait for the next BehaviorState (at the latest the heartbeat's)."""
        with self.lock:
            n = len(self.states)
        assert wait_until(lambda: len(self.states) > n, timeout=5), "no BehaviorState for 5 s"

    def last(self) -> BehaviorState | None:
        with self.lock:
            return self.states[-1] if self.states else None

    def with_seq(self, seq: int) -> list[BehaviorState]:
        with self.lock:
            return [s for s in self.states if s.source_seq == seq]

    def latest_diag(self) -> Diagnostics | None:
        with self.lock:
            return self.diags[-1] if self.diags else None

    def next_diag(self) -> Diagnostics:
        """The next Diagnostics to arrive: it tells what happened before it was published."""
        with self.lock:
            n = len(self.diags)
        assert wait_until(lambda: len(self.diags) > n, timeout=5), "no Diagnostics for 5 s"
        with self.lock:
            return self.diags[n]

    def close(self) -> None:
        self.node.close()


@pytest.fixture
def fsm(processes, router):
    # A decision waits ego_sync_timeout for its late EgoState, and the EgoState it is then
    # stepped on must be younger than ego_timeout: both above a loaded machine's delays
    # between two messages (the defaults, 0.1 and 0.5 s, are a car's; 0.5 s was passed once
    # with the machine's two cores busy with an evaluation beside the tests). A decision
    # waiting for its EgoState must not be taken for a stale one: decision_timeout above it.
    proc = processes.giveway(
        "fsm",
        "serve",
        "--connect",
        router,
        "--set",
        "ego_sync_timeout=1.0",
        "--set",
        "decision_timeout=2.0",
        "--set",
        "ego_timeout=2.0",
        name="fsm",
    )
    client = Client(router)
    yield proc, client
    client.close()


def _fail_safe(s: BehaviorState | None, text: str) -> bool:
    return (
        s is not None
        and s.state in ("YieldStop", "YieldWait")
        and s.target_speed == 0.0
        and text in s.reason
    )


def test_missing_inputs_give_a_fail_safe_stop_and_diagnostics(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15), "no BehaviorState"
    assert _fail_safe(c.last(), "fail-safe: no decision received"), c.last()
    assert c.last().source_seq is None
    assert wait_until(
        lambda: (
            (d := c.latest_diag()) is not None
            and {"decision/yield", "ego/state"} <= set(d.stale_inputs)
        ),
        timeout=10,
    ), c.latest_diag()
    assert proc.poll() is None


def test_one_state_per_decision_carrying_its_seq(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    for seq in range(1, 11):
        c.cycle(Clear(stop_line="L1", distance_to_stop_line=60.0 - seq), seq, speed=5.0)
        c.answer(seq)
    assert wait_until(lambda: all(c.with_seq(s) for s in range(1, 11)), timeout=5), [
        s.source_seq for s in c.states
    ]
    first = c.with_seq(10)[0]
    assert (
        first.state == "Forward" and first.target_speed > 5.0 and first.stamp == pytest.approx(c.t)
    )
    assert first.source_stamp == pytest.approx(c.t - 0.05)
    # The heartbeat republishes exactly the last outputs.
    assert wait_until(lambda: len(c.with_seq(10)) >= 2, timeout=5)
    assert len({s for s in c.with_seq(10)}) == 1

    for seq in range(11, 16):
        c.cycle(
            Yield(
                stop_line="L1", distance_to_stop_line=40.0, yield_to=[7], reason="collision with 7"
            ),
            seq,
            speed=5.0,
        )
        c.answer(seq)
    assert wait_until(lambda: bool(c.with_seq(15)), timeout=5)
    s = c.with_seq(15)[0]
    assert s.state == "YieldStop" and "[7]" in s.reason and s.stop_distance == pytest.approx(39.0)
    assert proc.poll() is None


def test_stale_decision_stops_at_the_last_known_line(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    # The start-up fail-safe stop is left only after clear_hold of clear decisions.
    c.drive_to_forward("L9", 50.0)
    # Decisions stop; ego state keeps flowing.
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not _fail_safe(c.last(), "stale decision"):
        c.t = round(c.t + 0.1, 6)
        c.ego(0.0)
        c.next_state()
    s = c.last()
    assert (
        s is not None
        and s.state in ("YieldStop", "YieldWait")
        and s.reason.startswith("fail-safe: stale decision")
    ), s
    assert s.source_seq is None and s.stop_distance == pytest.approx(49.0)
    assert wait_until(
        lambda: (d := c.latest_diag()) is not None and "decision/yield" in d.stale_inputs, timeout=5
    )
    assert proc.poll() is None


def test_bad_decisions_are_rejected_and_the_node_keeps_running(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    good = YieldDecision(
        stamp=1.0,
        source_stamp=1.0,
        source_seq=1,
        decision=Clear(stop_line="L", distance_to_stop_line=9.0),
    )
    body = msgpack.unpackb(encode(good, seq=int(time.time() * 1000), source="decider"), raw=False)
    body["version"] = [2, 0]
    c.raw_decision(b"\x00not msgpack\xff")
    c.raw_decision(msgpack.packb(body, use_bin_type=True))
    body["version"], body["seq"] = [1, 0], body["seq"] + 1
    body["payload"]["decision"]["distance_to_stop_line"] = float("nan")
    c.raw_decision(msgpack.packb(body, use_bin_type=True))
    c.raw_decision(
        encode(
            EgoState(
                stamp=1.0,
                pose=Pose(x=0, y=0, yaw=0),
                speed=1.0,
                dimensions=Dimensions(length=4, width=2),
            ),
            seq=5,
            source="x",
        )
    )

    def reasons() -> list[str]:
        d = c.latest_diag()
        return [r.reason for r in d.rejections if r.stream == "decision/yield"] if d else []

    assert wait_until(lambda: len(reasons()) >= 4, timeout=10), reasons()
    text = " ".join(reasons())
    assert "not a msgpack document" in text and "major version 2" in text
    assert "distance_to_stop_line" in text and "expected YieldDecision" in text
    assert _fail_safe(c.last(), "fail-safe: no decision received"), c.last()
    assert proc.poll() is None
    # Still serving: a valid decision is answered.
    c.cycle(Clear(stop_line="L", distance_to_stop_line=30.0), 77, speed=3.0)
    assert wait_until(lambda: bool(c.with_seq(77)), timeout=5)


def test_fail_safe_variant_and_missing_ego_state_stop(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    c.t += 0.1
    c.decide(Clear(stop_line="L2", distance_to_stop_line=30.0), 1)  # no EgoState ever sent
    assert wait_until(lambda: bool(c.with_seq(1)), timeout=5)
    assert _fail_safe(c.with_seq(1)[0], "no EgoState received"), c.with_seq(1)[0]
    for seq in range(2, 5):
        c.cycle(
            FailSafe(reason="prediction stale", stop_line="L2", distance_to_stop_line=30.0),
            seq,
            speed=0.0,
        )
        c.answer(seq)
    assert wait_until(lambda: bool(c.with_seq(4)), timeout=5)
    s = c.with_seq(4)[0]
    assert s.state in ("YieldStop", "YieldWait") and s.reason.startswith(
        "fail-safe: decider: prediction stale"
    ), s
    assert s.stop_distance == pytest.approx(29.0) and s.target_speed == 0.0
    assert proc.poll() is None


def test_a_decision_ahead_of_its_ego_state_is_stepped_on_that_ego_state(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    c.drive_to_forward("L3", 80.0)
    # The decision of the next instant overtakes that instant's EgoState (ego at 6 m/s then):
    # stepped on 6 m/s (the command restarts from the measured speed), not on the 0 m/s before.
    # Published from one session, the two arrive in this order.
    c.t = round(c.t + 0.1, 6)
    c.clear_from(c.t, 11, "L3", 79.0)
    c.ego(6.0)
    assert c.answer(11).target_speed > 5.0, c.answer(11)
    # One whose EgoState never comes is stepped after ego_sync_timeout on the latest there is.
    c.t = round(c.t + 0.1, 6)
    c.clear_from(c.t, 12, "L3", 79.0)
    assert c.answer(12).state == "Forward" and c.answer(12).target_speed > 5.0
    assert wait_until(
        lambda: (d := c.latest_diag()) is not None and d.counters.get("ego_sync_timeout", 0) >= 1,
        timeout=5,
    ), c.latest_diag()
    assert proc.poll() is None


def test_a_decision_behind_the_latest_ego_state_is_stepped_on_the_one_of_its_instant(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    c.drive_to_forward("L3", 80.0)
    # Perception latency: the EgoState of the next instant (6 m/s) is in before the decision
    # on the objects of this one (ego at 0 m/s then): stepped on 0 m/s, the command ramps up
    # from standstill; on the latest EgoState it would restart from 6 m/s. Published from one
    # session, the EgoState arrives first.
    instant = c.t
    c.t = round(c.t + 0.1, 6)
    c.ego(6.0)
    c.clear_from(instant, 11, "L3", 79.0, stamp=c.t)
    assert c.answer(11).target_speed < 3.0, c.answer(11)
    # and stepped at the decision's own time, not at the later EgoState's
    assert c.answer(11).stamp == pytest.approx(c.t), c.answer(11)
    stepped = c.t
    c.t = round(c.t + 0.1, 6)
    c.ego(6.0)
    c.clear_from(stepped, 12, "L3", 79.0, stamp=stepped + 0.05)
    assert c.answer(12).stamp == pytest.approx(stepped + 0.05), c.answer(12)
    assert proc.poll() is None


def test_a_decision_after_a_jump_in_pipeline_time_waits_for_its_ego_state(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    c.drive_to_forward("L4", 80.0)
    # A simulator's next episode, 100 s on: its first decision overtakes its first EgoState
    # (3 m/s). Stepped on that one, the restarted command starts from 3 m/s; on the last
    # one before the jump (0 m/s, 100 s old but just arrived) it would start from 0.
    c.t = round(c.t + 100.0, 6)
    c.clear_from(c.t, 11, "L4", 80.0)
    c.ego(3.0)
    assert c.answer(11).target_speed == pytest.approx(3.0), c.answer(11)
    # stepped when its EgoState arrived, not at the timeout: so says a Diagnostics sent after it
    assert (d := c.next_diag()) is None or d.counters.get("ego_sync_timeout", 0) == 0, d
    assert proc.poll() is None


def test_a_jump_in_pipeline_time_restarts_the_machine(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    c.drive_to_forward("L4", 80.0)
    # 100 s later ego drives at 3 m/s: restarted, the command starts from the measured speed;
    # carried over, 100 s of acceleration from the old command would ask for cruise speed.
    c.t = round(c.t + 100.0, 6)
    c.ego(3.0)
    c.decide(Clear(stop_line="L4", distance_to_stop_line=80.0), 11)
    assert wait_until(lambda: bool(c.with_seq(11)), timeout=5)
    assert c.with_seq(11)[0].target_speed == pytest.approx(3.0), c.with_seq(11)[0]
    assert wait_until(
        # the first input, 100 s after the start-up's pipeline time 0, was a restart too
        lambda: (d := c.latest_diag()) is not None and d.counters.get("restarts", 0) >= 2,
        timeout=5,
    ), c.latest_diag()
    assert proc.poll() is None


def test_a_decision_back_in_time_restarts_the_machine_an_ego_state_alone_does_not(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    c.drive_to_forward("L4", 80.0)
    assert wait_until(
        lambda: (d := c.latest_diag()) is not None and d.counters.get("restarts", 0) >= 1, timeout=5
    )
    restarts = c.latest_diag().counters["restarts"]
    # The source runs again from 50 s earlier: its EgoStates come first (no restart on those:
    # a single old one could be a stray), then its first decision, which restarts the machine
    # as a forward jump does. Carried over, the command would ramp on from the old drive's.
    c.t = round(c.t - 50.0, 6)
    c.ego(3.0)
    c.clear_from(c.t, 21, "L4", 80.0)
    assert c.answer(21).target_speed == pytest.approx(3.0), c.answer(21)
    # and it goes on from there in the new time: stepped at its own stamp, not the old drive's
    # (at once: decisions silent for decision_timeout would run the machine's time on)
    c.t = round(c.t + 0.1, 6)
    c.ego(3.0)
    c.clear_from(c.t, 22, "L4", 79.7)
    assert c.answer(22).stamp == pytest.approx(c.t), c.answer(22)
    assert wait_until(
        lambda: (d := c.latest_diag()) is not None and d.counters.get("restarts", 0) == restarts + 1,
        timeout=5,
    ), c.latest_diag()
    assert proc.poll() is None


def test_a_fail_safe_of_a_decider_without_predictions_does_not_restart_the_machine(fsm) -> None:
    proc, c = fsm
    assert wait_until(lambda: c.last() is not None, timeout=15)
    c.drive_to_forward("L4", 80.0)
    restarts = c.next_diag().counters.get("restarts", 0)
    # A decider restarted mid-drive that has had no predictions yet: its watchdog's FailSafe
    # is stamped with its silence since start-up (0.6 s), far behind the drive's time.
    lost = FailSafe(reason="no predictions for 0.6 s", missing_inputs=["prediction/objects"])
    c.decision_pub.put(YieldDecision(stamp=0.6, source_stamp=0.0, source_seq=0, decision=lost))
    stop = c.answer(0)
    assert stop.state == "YieldStop" and "decider: no predictions" in stop.reason, stop
    # its first real decision goes on in the drive's time, where the machine is: no restart
    # at either (a restart would count one back to 0.6 s and one forth to the drive's time)
    c.cycle(Clear(stop_line="L4", distance_to_stop_line=79.0), 31)
    c.answer(31)
    assert c.next_diag().counters.get("restarts", 0) == restarts
    assert proc.poll() is None
