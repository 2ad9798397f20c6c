"""The behaviour state machine's pure core, driven with a simulated ego.

Ego's speed follows the commanded target speed exactly and its position is integrated
with it, so "ego stops before the line" is checked on the kinematics the FSM commands.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from giveway.runtime.params import load_params
from giveway.services.fsm.machine import transition
from giveway.services.fsm.params import DEFAULT_PARAMS, FsmParams
from giveway.services.fsm.stopping import stopping_distance
from giveway.services.fsm.types import Decision, FsmState, Inputs, Leader, Outputs

P = load_params(FsmParams, DEFAULT_PARAMS)
DT = 0.1


def yield_at(d: float, line: str = "L1", kind: str = "yield") -> Decision:
    return Decision(
        kind="yield",
        stop_line=line,
        stop_line_kind=kind,
        distance_to_stop_line=d,
        reason="collision with 7",
        yield_to=(7,),
    )


def clear_at(
    d: float, line: str = "L1", kind: str = "yield", leader: Leader | None = None
) -> Decision:
    return Decision(
        kind="clear", stop_line=line, stop_line_kind=kind, distance_to_stop_line=d, leader=leader
    )


@dataclass
class World:
    """Ego on a straight route; the stop line sits at ``line_at`` [m]."""

    line_at: float = 60.0
    speed: float = P.cruise_speed
    x: float = 0.0
    t: float = 0.0
    params: FsmParams = P
    state: FsmState = field(default_factory=FsmState)
    trace: list[tuple[float, Outputs, float]] = field(
        default_factory=list
    )  # (t, outputs, distance to line)

    @property
    def dist(self) -> float:
        return self.line_at - self.x

    def step(
        self,
        decision: Decision | None,
        *,
        light: bool | None = None,
        light_at: float | None = None,
        ego_known: bool = True,
        stale_reason: str = "",
    ) -> Outputs:
        inputs = Inputs(
            decision=decision,
            ego_speed=self.speed if ego_known else None,
            stale_reason=stale_reason,
            traffic_light_red=light,
            traffic_light_distance=None if light_at is None else light_at - self.x,
        )
        self.state, out = transition(self.state, inputs, self.params, self.t)
        self.trace.append((self.t, out, self.dist))
        self.speed = out.target_speed
        self.x += self.speed * DT
        self.t = round(self.t + DT, 9)
        return out

    def run(
        self, seconds: float, decide: Callable[["World"], Decision | None], **kw: object
    ) -> Outputs:
        out = None
        for _ in range(round(seconds / DT)):
            out = self.step(decide(self), **kw)
        assert out is not None
        return out

    def states(self) -> list[str]:
        """Visited states in order, starting with the machine's initial Forward."""
        names = [FsmState().name] + [o.state for _, o, _ in self.trace]
        return [n for i, n in enumerate(names) if i == 0 or n != names[i - 1]]

    def changes(self) -> list[tuple[float, str, str]]:
        out = []
        previous = FsmState().name
        for t, o, _ in self.trace:
            if o.state != previous:
                out.append((t, previous, o.state))
            previous = o.state
        return out


# -- scenarios, one per transition of the machine -------------------------------------------


def _yield_then_clear(w: World) -> None:
    w.run(12.0, lambda w: yield_at(w.dist))
    w.run(3.0, lambda w: clear_at(w.dist))


def forward_to_yieldstop_to_yieldwait_to_forward() -> World:
    w = World()
    _yield_then_clear(w)
    return w


def follow_to_yieldstop() -> World:
    w = World(line_at=80.0)
    lead = Leader(gap=15.0, speed=P.cruise_speed, track_id=3)
    w.run(1.0, lambda w: clear_at(w.dist, leader=lead))
    w.run(10.0, lambda w: Decision(**{**yield_at(w.dist).__dict__, "leader": lead}))
    return w


def yieldstop_to_forward_while_moving() -> World:
    w = World(line_at=80.0)
    w.run(1.0, lambda w: yield_at(w.dist))
    w.run(1.5, lambda w: clear_at(w.dist))
    return w


def yieldwait_to_follow() -> World:
    w = World()
    w.run(12.0, lambda w: yield_at(w.dist))
    w.run(2.0, lambda w: clear_at(w.dist, leader=Leader(gap=8.0, speed=2.0, track_id=4)))
    return w


def forward_follow_forward() -> World:
    w = World(line_at=500.0)
    w.run(1.0, lambda w: Decision(kind="no_yield_area"))
    w.run(
        2.0,
        lambda w: Decision(
            kind="no_yield_area", leader=Leader(gap=12.0, speed=P.cruise_speed, track_id=5)
        ),
    )
    w.run(
        1.0,
        lambda w: Decision(
            kind="no_yield_area", leader=Leader(gap=60.0, speed=P.cruise_speed, track_id=5)
        ),
    )
    return w


def stop_line_clear() -> World:
    w = World(line_at=50.0)
    w.run(25.0, lambda w: clear_at(w.dist, line="S1", kind="stop"))
    return w


def stop_line_then_yield() -> World:
    w = World(line_at=50.0)
    w.run(20.0, lambda w: yield_at(w.dist, line="S2", kind="all_way_stop"))
    w.run(3.0, lambda w: clear_at(w.dist, line="S2", kind="all_way_stop"))
    return w


def stop_line_vanishes() -> World:
    w = World(line_at=100.0)
    w.run(2.0, lambda w: clear_at(w.dist, line="S3", kind="stop"))
    w.run(1.0, lambda w: Decision(kind="no_yield_area"))
    return w


def emergency_for_yield_then_wait_then_forward() -> World:
    w = World(line_at=8.0)  # 8 m at 8.33 m/s: a comfortable stop needs ~14 m
    w.run(6.0, lambda w: yield_at(w.dist))
    w.run(3.0, lambda w: clear_at(w.dist))
    return w


def emergency_for_leader_then_follow() -> World:
    w = World(line_at=500.0)
    w.run(0.5, lambda w: Decision(kind="no_yield_area"))
    w.run(
        5.0, lambda w: Decision(kind="no_yield_area", leader=Leader(gap=1.0, speed=0.0, track_id=9))
    )
    return w


def yieldstop_to_emergency() -> World:
    w = World(line_at=100.0)
    w.run(0.5, lambda w: yield_at(w.dist))
    # The decider re-measures the line much closer (a map correction) while ego must yield.
    w.run(3.0, lambda w: yield_at(w.dist - 85.0))
    return w


def traffic_light_cycle() -> World:
    w = World(line_at=500.0)
    w.run(15.0, lambda w: Decision(kind="no_yield_area"), light=True, light_at=40.0)
    w.run(2.0, lambda w: Decision(kind="no_yield_area"), light=False)
    return w


def traffic_light_green_while_stopping() -> World:
    w = World(line_at=500.0)
    w.run(1.0, lambda w: Decision(kind="no_yield_area"), light=True, light_at=60.0)
    w.run(1.0, lambda w: Decision(kind="no_yield_area"), light=False)
    return w


def fail_safe_at_line_then_clear() -> World:
    w = World(line_at=60.0)
    w.run(
        12.0,
        lambda w: Decision(
            kind="fail_safe",
            reason="prediction stale",
            stop_line="L1",
            distance_to_stop_line=w.dist,
        ),
    )
    w.run(2.0, lambda w: clear_at(w.dist))
    return w


CUT_IN = Leader(gap=1.0, speed=0.0, track_id=11)
CRUISING = Leader(gap=15.0, speed=P.cruise_speed, track_id=12)


def emergency_for_leader_then_forward() -> World:
    w = World(line_at=500.0)
    w.run(0.5, lambda w: Decision(kind="no_yield_area", leader=CUT_IN))
    w.run(3.0, lambda w: Decision(kind="no_yield_area"))
    return w


def follow_then_cut_in() -> World:
    w = World(line_at=500.0)
    w.run(1.0, lambda w: Decision(kind="no_yield_area", leader=CRUISING))
    w.run(1.0, lambda w: Decision(kind="no_yield_area", leader=CUT_IN))
    return w


def follow_to_stop_line() -> World:
    w = World(line_at=200.0)
    w.run(1.0, lambda w: Decision(kind="no_yield_area", leader=CRUISING))
    w.run(1.0, lambda w: clear_at(30.0, line="S", kind="stop", leader=CRUISING))
    return w


def stop_line_then_cut_in() -> World:
    w = World(line_at=60.0)
    w.run(1.0, lambda w: clear_at(w.dist, line="S", kind="stop"))
    w.run(1.0, lambda w: clear_at(w.dist, line="S", kind="stop", leader=CUT_IN))
    return w


def traffic_light_then_cut_in() -> World:
    w = World(line_at=500.0)
    w.run(1.0, lambda w: Decision(kind="no_yield_area"), light=True, light_at=60.0)
    w.run(1.0, lambda w: Decision(kind="no_yield_area", leader=CUT_IN), light=True, light_at=60.0)
    return w


def yieldstop_to_follow() -> World:
    w = World(line_at=80.0)
    w.run(1.0, lambda w: yield_at(w.dist))
    w.run(1.5, lambda w: clear_at(w.dist, leader=Leader(gap=12.0, speed=3.0, track_id=13)))
    return w


SCENARIOS: dict[tuple[str, str], Callable[[], World]] = {
    ("EmergencyStop", "Forward"): emergency_for_leader_then_forward,
    ("Follow", "EmergencyStop"): follow_then_cut_in,
    ("Follow", "StopLineStop"): follow_to_stop_line,
    ("StopLineStop", "EmergencyStop"): stop_line_then_cut_in,
    ("TrafficLightStop", "EmergencyStop"): traffic_light_then_cut_in,
    ("YieldStop", "Follow"): yieldstop_to_follow,
    ("Forward", "YieldStop"): forward_to_yieldstop_to_yieldwait_to_forward,
    ("YieldStop", "YieldWait"): forward_to_yieldstop_to_yieldwait_to_forward,
    ("YieldWait", "Forward"): forward_to_yieldstop_to_yieldwait_to_forward,
    ("Follow", "YieldStop"): follow_to_yieldstop,
    ("Forward", "Follow"): forward_follow_forward,
    ("Follow", "Forward"): forward_follow_forward,
    ("YieldStop", "Forward"): yieldstop_to_forward_while_moving,
    ("YieldWait", "Follow"): yieldwait_to_follow,
    ("Forward", "StopLineStop"): stop_line_clear,
    ("StopLineStop", "StopLineWait"): stop_line_clear,
    ("StopLineWait", "Forward"): stop_line_clear,
    ("StopLineWait", "YieldWait"): stop_line_then_yield,
    ("StopLineStop", "Forward"): stop_line_vanishes,
    ("Forward", "EmergencyStop"): emergency_for_yield_then_wait_then_forward,
    ("EmergencyStop", "YieldWait"): emergency_for_yield_then_wait_then_forward,
    ("EmergencyStop", "Follow"): emergency_for_leader_then_follow,
    ("YieldStop", "EmergencyStop"): yieldstop_to_emergency,
    ("Forward", "TrafficLightStop"): traffic_light_cycle,
    ("TrafficLightStop", "TrafficLightWait"): traffic_light_cycle,
    ("TrafficLightWait", "Forward"): traffic_light_cycle,
    ("TrafficLightStop", "Forward"): traffic_light_green_while_stopping,
}


@pytest.mark.parametrize("edge", list(SCENARIOS), ids=[f"{a}->{b}" for a, b in SCENARIOS])
def test_transition_is_exercised(edge: tuple[str, str]) -> None:
    w = SCENARIOS[edge]()
    assert edge in {(a, b) for _, a, b in w.changes()}, w.states()


def test_yield_stops_before_the_line_then_goes_after_the_hold() -> None:
    w = forward_to_yieldstop_to_yieldwait_to_forward()
    assert w.states() == ["Forward", "YieldStop", "YieldWait", "Forward"]
    stopped = [(t, d) for t, o, d in w.trace if o.state == "YieldWait"]
    assert stopped and all(0.0 < d <= P.stop_margin + P.overshoot_tolerance for _, d in stopped)
    first_clear = 12.0
    left = next(t for t, a, b in w.changes() if a == "YieldWait")
    assert left >= first_clear + P.clear_hold - 1e-9
    assert w.trace[-1][1].target_speed > 0.0


def test_yield_reason_names_the_agents() -> None:
    w = World()
    out = w.step(yield_at(50.0))
    assert (
        out.state == "YieldStop"
        and "[7]" in out.reason
        and out.stop_distance == pytest.approx(50.0 - P.stop_margin)
    )


def test_committed_keeps_going() -> None:
    w = World(line_at=10.0)
    out = w.run(
        1.0, lambda w: Decision(kind="committed", stop_line="L1", distance_to_stop_line=w.dist)
    )
    assert {o.state for _, o, _ in w.trace} == {"Forward"}
    assert out.target_speed == pytest.approx(P.cruise_speed) and "committed" in out.reason


def test_stop_line_waits_the_minimum_time_at_zero_speed() -> None:
    w = stop_line_clear()
    waits = [t for t, o, _ in w.trace if o.state == "StopLineWait"]
    assert waits[-1] - waits[0] >= P.stop_line_wait - DT - 1e-9
    assert all(o.target_speed == 0.0 for _, o, _ in w.trace if o.state == "StopLineWait")
    # served once: the line behind ego does not stop it again
    assert w.states()[-1] == "Forward" and w.trace[-1][1].target_speed > 0.0


def test_stop_line_then_yield_stays_until_clear() -> None:
    w = stop_line_then_yield()
    assert w.states()[-3:] == ["StopLineWait", "YieldWait", "Forward"]


def test_fail_safe_decision_stops_at_the_line() -> None:
    w = fail_safe_at_line_then_clear()
    stopping = [(o, d) for _, o, d in w.trace if o.state in ("YieldStop", "YieldWait")]
    assert stopping and all(
        o.reason.startswith("fail-safe: decider: prediction stale") for o, _ in stopping
    )
    assert min(d for _, d in stopping) > 0.0
    assert "YieldWait" in w.states() and w.states()[-1] == "Forward"


def test_fail_safe_without_stop_line_is_a_comfortable_stop() -> None:
    w = World(line_at=1000.0)
    w.run(0.5, lambda w: Decision(kind="no_yield_area"))
    w.run(15.0, lambda w: Decision(kind="fail_safe", reason="map missing"))
    decels = [o.deceleration for _, o, _ in w.trace]
    assert w.trace[-1][1].target_speed == 0.0 and w.states()[-1] == "YieldWait"
    assert max(decels) <= P.max_decel + 1e-9
    assert all("comfortable stop" in o.reason for _, o, _ in w.trace if o.state == "YieldStop")
    assert w.trace[-1][1].reason == "fail-safe: decider: map missing"


def test_missing_ego_state_is_fail_safe() -> None:
    w = World()
    out = w.step(
        Decision(kind="no_yield_area"), ego_known=False, stale_reason="no EgoState received"
    )
    assert out.state == "YieldStop" and out.reason.startswith("fail-safe: no EgoState received")


def test_emergency_uses_hard_braking_only_there() -> None:
    w = emergency_for_yield_then_wait_then_forward()
    em = [o for _, o, _ in w.trace if o.state == "EmergencyStop"]
    assert em and em[0].deceleration == P.max_emergency_decel
    assert "inside the comfortable stopping distance" in em[0].reason
    for (_, a, _), (_, b, _) in zip(w.trace, w.trace[1:], strict=False):
        if b.state != "EmergencyStop":
            assert a.target_speed - b.target_speed <= P.max_decel * DT + 1e-9


def test_traffic_light_unknown_keeps_stopping() -> None:
    w = World(line_at=500.0)
    w.run(1.0, lambda w: Decision(kind="no_yield_area"), light=True, light_at=40.0)
    out = w.run(2.0, lambda w: Decision(kind="no_yield_area"), light=None)
    assert out.state == "TrafficLightStop" and "unknown" in out.reason


def test_follow_converges_to_the_time_gap() -> None:
    w = World(line_at=1e4, speed=5.0)
    lead_x = [30.0]

    def decide(w: World) -> Decision:
        lead_x[0] += 5.0 * DT
        return Decision(
            kind="no_yield_area", leader=Leader(gap=lead_x[0] - w.x, speed=5.0, track_id=1)
        )

    out = w.run(60.0, decide)
    assert out.state == "Follow"
    assert lead_x[0] - w.x == pytest.approx(
        P.follow_standstill_gap + P.follow_time_gap * 5.0, abs=0.5
    )


def test_alternating_decisions_do_not_flicker() -> None:
    """10 Hz yield/clear alternation for 5 s: at most one state change per hold period."""
    for start_speed in (P.cruise_speed, 0.0):
        w = World(line_at=40.0, speed=start_speed)
        w.run(5.0, lambda w: yield_at(w.dist) if round(w.t / DT) % 2 == 0 else clear_at(w.dist))
        times = [t for t, _, _ in w.changes()]
        assert all(b - a >= P.clear_hold - 1e-9 for a, b in zip(times, times[1:], strict=False)), (
            w.changes()
        )
        assert len(times) <= 5.0 / P.clear_hold
        assert "Forward" not in [b for _, _, b in w.changes()]


def test_stale_decision_stops_before_the_line() -> None:
    """Decisions stop arriving while ego approaches; the node's timeout feeds stale inputs."""
    for line_at in (45.0, 60.0, 90.0):
        w = World(line_at=line_at)
        last_decision = 0.0
        while w.t < 30.0:
            if w.t < 1.0:
                w.step(clear_at(w.dist))
                last_decision = w.t
            elif w.t - last_decision > P.decision_timeout:
                w.step(None, stale_reason="stale decision")
            else:
                _coast(w)
        assert w.speed == 0.0, line_at
        assert 0.0 < w.dist, (line_at, w.dist)
        assert w.trace[-1][1].reason.startswith("fail-safe: stale decision")


def _coast(w: World) -> None:
    # Between decisions the node only republishes: ego keeps the last command.
    w.x += w.speed * DT
    w.t = round(w.t + DT, 9)


@settings(max_examples=60, deadline=None)
@given(v0=st.floats(0.0, 14.0), d0=st.floats(0.0, 150.0))
def test_reachable_yield_line_is_never_overrun(v0: float, d0: float) -> None:
    w = World(line_at=d0, speed=v0)
    # The first call has no dt to brake in: ego covers v0·DT before the machine can act.
    comfortable = stopping_distance(v0, 0.0, P.max_decel, P.max_jerk)
    spare = d0 - v0 * DT - P.stop_margin + P.overshoot_tolerance - comfortable
    w.run(40.0, lambda w: yield_at(w.dist))
    if spare > 0.2:
        assert "EmergencyStop" not in w.states()
        assert w.speed == 0.0 and w.dist >= P.stop_margin - P.overshoot_tolerance - 1e-6
    elif spare < -0.2:
        assert "EmergencyStop" in w.states()[1:3]
    prev = None
    for _, o, _ in w.trace:
        assert 0.0 <= o.target_speed <= max(P.cruise_speed, v0) + 1e-9
        if prev is not None and o.state != "EmergencyStop":
            assert prev.target_speed - o.target_speed <= P.max_decel * DT + 1e-9
            assert (
                o.deceleration - prev.deceleration <= P.max_jerk * DT + 1e-9
                or prev.state == "EmergencyStop"
            )
        prev = o


def test_transition_is_deterministic_and_pure() -> None:
    a, b = World(), World()
    for w in (a, b):
        w.run(6.0, lambda w: yield_at(w.dist) if w.t < 3 else clear_at(w.dist))
    assert [o for _, o, _ in a.trace] == [o for _, o, _ in b.trace]


def test_pipeline_time_never_runs_backwards() -> None:
    s, _ = transition(
        FsmState(), Inputs(decision=Decision(kind="no_yield_area"), ego_speed=5.0), P, 10.0
    )
    s2, out = transition(s, Inputs(decision=Decision(kind="no_yield_area"), ego_speed=5.0), P, 9.0)
    assert s2.stamp == 10.0 and out.target_speed == pytest.approx(5.0)
    assert math.isfinite(out.deceleration)


def test_stale_decision_inside_the_comfortable_distance_is_a_comfortable_stop() -> None:
    # The decider, were it alive, would call ego committed here: no hard braking for silence.
    w = World(line_at=15.0)
    w.step(clear_at(w.dist))
    out = w.run(15.0, lambda w: None, stale_reason="stale decision")
    assert "EmergencyStop" not in w.states() and out.target_speed == 0.0
    assert "comfortable stop" in w.trace[1][1].reason
    assert max(o.deceleration for _, o, _ in w.trace) <= P.max_decel + 1e-9


@pytest.mark.parametrize("v0,a0", [(8.0, 0.0), (3.0, 1.0), (0.5, 0.0), (12.0, 2.5)])
def test_stopping_distance_matches_integration(v0: float, a0: float) -> None:
    v, a, x, dt = v0, a0, 0.0, 1e-4
    while v > 0.0:
        a = min(P.max_decel, a + P.max_jerk * dt)
        x += v * dt
        v -= a * dt
    assert stopping_distance(v0, a0, P.max_decel, P.max_jerk) == pytest.approx(
        x, rel=1e-2, abs=1e-2
    )


@pytest.mark.parametrize(
    "kind,stop,wait",
    [("yield", "YieldStop", "YieldWait"), ("stop", "StopLineStop", "StopLineWait")],
)
def test_stopped_behind_a_leader_is_not_yet_at_the_line(kind: str, stop: str, wait: str) -> None:
    w = World(line_at=60.0)

    def decide(w: World, leader: bool) -> Decision:
        d = (
            yield_at(w.dist, kind=kind)
            if kind == "yield"
            else clear_at(w.dist, line="S", kind=kind)
        )
        lead = Leader(gap=40.0 - w.x, speed=0.0, track_id=2) if leader else None
        return Decision(**{**d.__dict__, "leader": lead})

    w.run(12.0, lambda w: decide(w, True))
    assert w.speed < P.stopped_speed and w.dist > 15.0 and w.trace[-1][1].state == stop
    assert "EmergencyStop" not in w.states()
    w.run(25.0, lambda w: decide(w, False))
    assert wait in w.states()
    assert all(d > 0.0 for _, o, d in w.trace if o.state in (stop, wait))
    at_wait = next(d for _, o, d in w.trace if o.state == wait)
    assert at_wait <= P.stop_margin + P.stop_check_distance


def test_a_committed_decision_leaves_a_stop_without_the_clear_hold() -> None:
    # Committed: ego is past the pass-judge line or its front is in the conflict area;
    # waiting out clear_hold there is what kept it standing in the junction.
    w = World()
    w.run(12.0, lambda w: yield_at(w.dist))
    assert w.state.name == "YieldWait"
    committed = Decision(kind="committed", stop_line="L1", distance_to_stop_line=w.dist)
    start = w.t
    w.run(P.min_stop_dwell, lambda w: committed)
    left = next(t for t, a, b in w.changes() if a == "YieldWait")
    assert left - start < P.clear_hold - 1e-9
    assert w.state.name == "Forward" and w.trace[-1][1].target_speed > 0.0
    # a plain clear still waits for the hold
    w2 = World()
    w2.run(12.0, lambda w: yield_at(w.dist))
    w2.run(P.clear_hold - DT, lambda w: clear_at(w.dist))
    assert w2.state.name == "YieldWait"
