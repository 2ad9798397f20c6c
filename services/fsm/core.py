"""The behaviour state machine, pure: ``transition(state, inputs, params, now)``.

OpenPlanner's behaviour states (paper Figure 2: Forward, Follow, StopLineStop/Wait,
TrafficLightStop/Wait, Emergency) extended with the paper's YieldStop (decelerate to
zero at the yield stop line) and YieldWait (stopped, the yield condition persists).

Every call also produces the longitudinal command: a target speed toward the stop point
d ahead that may rise to v = sqrt(2·brake_start_decel·d) and above that brakes with the
smallest deceleration that, grown by at most ``max_jerk·dt`` per call, stops ego at the
point; it never exceeds ``max_decel`` outside EmergencyStop.

Flicker (the authors fixed YieldStop -> Follow -> Forward -> YieldStop oscillation):
a stop or wait state is left only after ``min_stop_dwell`` in it *and* ``clear_hold``
of uninterrupted clear decisions, so a decision alternating every cycle keeps ego stopped.
"""

import math
from dataclasses import dataclass, replace
from typing import Literal

from giveway.schemas.v1.behavior import StateName
from giveway.services.fsm.params import FsmParams

DecisionKind = Literal["no_yield_area", "clear", "yield", "committed", "fail_safe"]
Situation = Literal["clear", "yield", "fail_safe"]

STOP_STATES: frozenset[str] = frozenset({"YieldStop", "StopLineStop", "TrafficLightStop"})
WAIT_STATES: frozenset[str] = frozenset({"YieldWait", "StopLineWait", "TrafficLightWait"})
STOP_SIGN_KINDS: frozenset[str] = frozenset({"stop", "all_way_stop"})
MAX_REASON = 500


@dataclass(frozen=True)
class Leader:
    """The vehicle ahead of ego on its route."""

    gap: float  # [m] bumper to bumper
    speed: float  # [m/s]
    track_id: int = 0


@dataclass(frozen=True)
class Decision:
    """What the FSM needs from a YieldDecision."""

    kind: DecisionKind
    stop_line: str | None = None
    # None: not stated (FailSafe), keep what is known of the line
    stop_line_kind: str | None = "yield"
    distance_to_stop_line: float | None = None  # [m] ego's front bumper to the line along its route, negative once past
    reason: str = ""
    yield_to: tuple[int, ...] = ()
    leader: Leader | None = None


@dataclass(frozen=True)
class Inputs:
    decision: Decision | None  # None: no fresh decision (stale or never received)
    ego_speed: float | None  # [m/s]; None: no fresh EgoState
    stale_reason: str = ""  # why decision or ego_speed is None, for the reason text
    # No v1 stream carries traffic-light state: the node always passes None.
    traffic_light_red: bool | None = None
    traffic_light_distance: float | None = None  # [m] to the light's stop line


@dataclass(frozen=True)
class Outputs:
    state: StateName
    target_speed: float  # [m/s]
    stop_distance: float | None  # [m] to the stop point
    deceleration: float  # [m/s²] commanded
    since: float  # [s] pipeline time the state was entered
    reason: str


@dataclass(frozen=True)
class FsmState:
    """Everything the machine remembers between calls."""

    name: StateName = "Forward"
    since: float = 0.0
    stamp: float | None = None  # pipeline time of the last call; None before the first
    reason: str = "start"
    speed_cmd: float = 0.0  # [m/s] last target speed
    decel_cmd: float = 0.0  # [m/s²] last commanded deceleration
    clear_since: float | None = None  # start of the current run of clear decisions
    line_id: str | None = None  # the stop line the last decision named
    line_kind: str = "yield"
    line_distance: float | None = None  # [m] to it, dead-reckoned between decisions
    virtual_stop: float | None = None  # [m] to a comfortable stop point when no line is usable
    light_distance: float | None = None  # [m] to the traffic light's stop line
    served_line: str | None = None  # the stop-sign line ego has already stopped at


class _Step:
    """Scratch space of one transition (mutable, local to one call)."""

    def __init__(self, state: FsmState, inputs: Inputs, p: FsmParams, now: float) -> None:
        self.p = p
        self.inputs = inputs
        self.prev = state
        self.now = now
        self.dt = 0.0 if state.stamp is None else now - state.stamp
        measured = inputs.ego_speed
        if state.stamp is None:
            speed, decel = max(measured or 0.0, 0.0), 0.0
        else:
            speed, decel = state.speed_cmd, state.decel_cmd
        # As Autoware's smoother: restart from the measured speed when ego does not follow.
        if measured is not None and abs(measured - speed) > p.speed_resync:
            speed = max(measured, 0.0)
        self.speed = speed
        self.decel = decel
        self.measured = max(measured, 0.0) if measured is not None else speed
        travelled = self.measured * self.dt
        self.stopped = self.measured < p.stopped_speed

        d = inputs.decision
        self.line_id, self.line_kind, self.line_distance = (
            state.line_id,
            state.line_kind,
            state.line_distance,
        )
        if d is not None and d.stop_line is not None and d.distance_to_stop_line is not None:
            known = state.line_kind if d.stop_line == state.line_id else "yield"
            self.line_id, self.line_kind = d.stop_line, d.stop_line_kind or known
            self.line_distance = d.distance_to_stop_line
        elif d is not None and d.kind == "no_yield_area":
            self.line_id, self.line_distance = None, None
        elif self.line_distance is not None:
            self.line_distance -= travelled
        self.virtual_stop = None if state.virtual_stop is None else state.virtual_stop - travelled
        if inputs.traffic_light_distance is not None:
            self.light_distance: float | None = inputs.traffic_light_distance
        elif state.light_distance is not None and inputs.traffic_light_red is not False:
            self.light_distance = state.light_distance - travelled
        else:
            self.light_distance = None
        self.served_line = state.served_line
        self.leader = d.leader if d is not None else None

        self.situation, self.why = _classify(inputs)
        self.committed = d is not None and d.kind == "committed" and inputs.ego_speed is not None
        if self.situation == "clear":
            self.clear_since = state.clear_since if state.clear_since is not None else now
        else:
            self.clear_since = None

    # -- predicates ------------------------------------------------------------------
    @property
    def dwell_ok(self) -> bool:
        return self.now - self.prev.since >= self.p.min_stop_dwell - 1e-9

    @property
    def hold_ok(self) -> bool:
        # A committed ego (past the pass-judge line, or with its front in the conflict area)
        # must clear the area now: waiting out the hold there is what blocks the junction.
        if self.committed:
            return True
        return (
            self.clear_since is not None and self.now - self.clear_since >= self.p.clear_hold - 1e-9
        )

    def hold_text(self) -> str:
        held = 0.0 if self.clear_since is None else self.now - self.clear_since
        return f"clear for {held:.1f} of {self.p.clear_hold:.1f} s hold"

    def comfortable_distance(self) -> float:
        return stopping_distance(
            max(self.speed, self.measured), self.decel, self.p.max_decel, self.p.max_jerk
        )

    def reachable(self, stop_point: float) -> bool:
        """A stop point [m] ahead that a comfortable stop from the current speed still reaches."""
        return stop_point + self.p.overshoot_tolerance >= self.comfortable_distance()

    def line_stop_point(self) -> float | None:
        return None if self.line_distance is None else self.line_distance - self.p.stop_margin

    def stop_point(self, name: str) -> float | None:
        """[m] to where ego stops in ``name``: a light's line, a comfortable point or the line."""
        if name in ("TrafficLightStop", "TrafficLightWait") and self.light_distance is not None:
            return self.light_distance - self.p.stop_margin
        if self.virtual_stop is not None:
            return self.virtual_stop
        return self.line_stop_point()

    def arrived(self, name: str) -> bool:
        """Stopped at the stop point, not short of it (e.g. behind a leader)."""
        point = self.stop_point(name)
        return self.stopped and (point is None or point <= self.p.stop_check_distance)

    def follow_cap(self) -> float:
        """[m/s] the leader allows: the speed whose time gap fits the gap, and one from which a
        ``brake_start_decel`` stop ends ``follow_standstill_gap`` behind a leader braking so."""
        if self.leader is None:
            return math.inf
        p, lead = self.p, self.leader
        room = lead.gap - p.follow_standstill_gap
        by_time_gap = room / p.follow_time_gap
        by_stop = math.sqrt(max(0.0, 2.0 * p.brake_start_decel * room + max(lead.speed, 0.0) ** 2))
        return max(0.0, min(by_time_gap, by_stop))

    def emergency(self) -> str | None:
        p = self.p
        point = self.line_stop_point()
        if self.situation == "yield" and point is not None and not self.reachable(point):
            return (
                f"emergency: must yield ({self.why}) but stop line {self.line_id} is "
                f"{self.line_distance:.1f} m ahead, "
                f"inside the comfortable stopping distance {self.comfortable_distance():.1f} m"
            )
        lead = self.leader
        if lead is not None and not self.stopped:
            closing = self.measured - lead.speed
            room = max(lead.gap - p.emergency_gap, 1e-3)
            if lead.gap < p.emergency_gap or (
                closing > 0.0 and closing * closing / (2.0 * room) > p.max_decel
            ):
                return (
                    f"emergency: leader {lead.track_id} at {lead.gap:.1f} m "
                    f"closing at {closing:.1f} m/s"
                )
        return None


def stopping_distance(speed: float, decel: float, max_decel: float, max_jerk: float) -> float:
    """[m] to standstill from ``speed`` [m/s] when the deceleration ``decel`` [m/s²] may grow
    by ``max_jerk`` [m/s³] up to ``max_decel`` [m/s²] (the comfortable stop this FSM commands)."""
    v, a0 = max(speed, 0.0), min(max(decel, 0.0), max_decel)
    if v == 0.0:
        return 0.0
    ramp = (max_decel - a0) / max_jerk
    lost = a0 * ramp + 0.5 * max_jerk * ramp * ramp
    if lost >= v:  # standstill before the deceleration reaches max_decel
        ramp = (-a0 + math.sqrt(a0 * a0 + 2.0 * max_jerk * v)) / max_jerk
        return v * ramp - 0.5 * a0 * ramp * ramp - max_jerk * ramp**3 / 6.0
    covered = v * ramp - 0.5 * a0 * ramp * ramp - max_jerk * ramp**3 / 6.0
    rest = v - lost
    return covered + rest * rest / (2.0 * max_decel)


def required_decel(
    speed: float, decel: float, distance: float, max_decel: float, max_jerk: float
) -> float:
    """[m/s²] the smallest deceleration plateau that, reached from ``decel`` at ``max_jerk``,
    stops ``speed`` within ``distance`` [m]; ``max_decel`` if even that is not enough."""
    if distance <= 1e-6:
        return max_decel
    lo, hi = 1e-3, max_decel
    if stopping_distance(speed, min(decel, hi), hi, max_jerk) >= distance:
        return max_decel
    if stopping_distance(speed, min(decel, lo), lo, max_jerk) <= distance:
        return lo
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if stopping_distance(speed, min(decel, mid), mid, max_jerk) > distance:
            lo = mid
        else:
            hi = mid
    return hi


def _classify(inputs: Inputs) -> tuple[Situation, str]:
    d = inputs.decision
    if inputs.ego_speed is None:
        return "fail_safe", f"fail-safe: {inputs.stale_reason or 'no ego state'}"
    if d is None:
        return "fail_safe", f"fail-safe: {inputs.stale_reason or 'no decision'}"
    if d.kind == "fail_safe":
        return "fail_safe", f"fail-safe: decider: {d.reason}"
    if d.kind == "yield":
        return (
            "yield",
            f"yield to {list(d.yield_to)}: {d.reason}" if d.yield_to else d.reason or "yield",
        )
    if d.kind == "committed":
        return "clear", f"committed past the pass-judge line of {d.stop_line}"
    if d.kind == "clear":
        return "clear", f"clear at {d.stop_line_kind} line {d.stop_line}"
    return "clear", "no yield area ahead"


# -- state handlers: each returns the next state's name and reason ---------------------------


def _moving(s: _Step) -> tuple[StateName, str]:
    """Where ego goes from Forward / Follow, and where every stop state hands over to."""
    p = s.p
    s.virtual_stop = None
    if (why := s.emergency()) is not None:
        return "EmergencyStop", why
    if s.inputs.traffic_light_red is True and s.light_distance is not None:
        if s.reachable(s.light_distance - p.stop_margin):
            return "TrafficLightStop", f"red traffic light {s.light_distance:.1f} m ahead"
    note = ""
    point = s.line_stop_point()
    if s.line_kind in STOP_SIGN_KINDS and point is not None and s.line_id != s.served_line:
        if s.reachable(point):
            return (
                "StopLineStop",
                f"{s.line_kind} line {s.line_id} {s.line_distance:.1f} m ahead: stop and wait",
            )
        # Too close to stop comfortably and nothing to yield to (else emergency above): pass it.
        s.served_line = s.line_id
        note = f"; {s.line_kind} line {s.line_id} inside the comfortable stopping distance, passing"
    if s.situation == "yield":
        return "YieldStop", s.why
    if s.situation == "fail_safe":
        return _fail_safe_stop(s)
    lead = s.leader
    if lead is not None:
        reach = p.follow_distance + (p.follow_hysteresis if s.prev.name == "Follow" else 0.0)
        if lead.gap < reach or s.follow_cap() < p.cruise_speed:
            return "Follow", f"following track {lead.track_id} at {lead.gap:.1f} m ({s.why}){note}"
    return "Forward", s.why + note


def _fail_safe_stop(s: _Step) -> tuple[StateName, str]:
    point = s.line_stop_point()
    if point is not None and s.reachable(point):
        s.virtual_stop = None
        return "YieldStop", f"{s.why}; stop at line {s.line_id}"
    if s.virtual_stop is None:
        v = max(s.speed, s.measured)
        s.virtual_stop = v * v / (2.0 * s.p.brake_start_decel)
    return "YieldStop", f"{s.why}; no reachable stop line: comfortable stop"


def _yield_stop(s: _Step) -> tuple[StateName, str]:
    if (why := s.emergency()) is not None:
        return "EmergencyStop", why
    if s.situation == "clear":
        if s.hold_ok and s.dwell_ok:
            return _moving(s)
        return "YieldStop", f"{s.prev.reason.split(' | ')[0]} | {s.hold_text()}"
    if s.situation == "yield":
        s.virtual_stop = None
        name, why = "YieldStop", s.why
    else:
        name, why = _fail_safe_stop(s)
    if s.arrived(name) and s.dwell_ok:
        return "YieldWait", why
    return name, why


def _yield_wait(s: _Step) -> tuple[StateName, str]:
    if s.situation == "clear":
        if s.hold_ok and s.dwell_ok:
            return _moving(s)
        return "YieldWait", f"{s.prev.reason.split(' | ')[0]} | {s.hold_text()}"
    return "YieldWait", s.why


def _stop_line_stop(s: _Step) -> tuple[StateName, str]:
    if (why := s.emergency()) is not None:
        return "EmergencyStop", why
    still_there = (
        s.line_kind in STOP_SIGN_KINDS
        and s.line_distance is not None
        and s.line_id != s.served_line
    )
    if not still_there and s.dwell_ok:
        return _moving(s)
    if s.arrived("StopLineStop") and s.dwell_ok:
        return "StopLineWait", f"stopped at {s.line_kind} line {s.line_id}"
    return "StopLineStop", s.prev.reason


def _stop_line_wait(s: _Step) -> tuple[StateName, str]:
    waited = s.now - s.prev.since
    need = max(s.p.stop_line_wait, s.p.min_stop_dwell)
    if waited < need - 1e-9:
        return (
            "StopLineWait",
            f"waiting at {s.line_kind} line {s.line_id}: {waited:.1f} of {need:.1f} s",
        )
    if s.situation == "clear" and s.hold_ok:
        s.served_line = s.line_id
        return _moving(s)
    if s.situation == "yield":
        s.served_line = s.line_id
        return "YieldWait", s.why
    if s.situation == "clear":
        return "StopLineWait", f"waited at {s.line_kind} line {s.line_id} | {s.hold_text()}"
    return "StopLineWait", s.why


def _traffic_light_stop(s: _Step) -> tuple[StateName, str]:
    if (why := s.emergency()) is not None:
        return "EmergencyStop", why
    if s.inputs.traffic_light_red is False and s.dwell_ok:
        return _moving(s)
    if s.arrived("TrafficLightStop") and s.dwell_ok:
        return "TrafficLightWait", "stopped at a red traffic light"
    return "TrafficLightStop", _light_text(s)


def _traffic_light_wait(s: _Step) -> tuple[StateName, str]:
    if s.inputs.traffic_light_red is False and s.dwell_ok:
        return _moving(s)
    return "TrafficLightWait", _light_text(s)


def _light_text(s: _Step) -> str:
    if s.inputs.traffic_light_red is None:
        return "traffic light state unknown: treated as red"
    return "red traffic light" if s.inputs.traffic_light_red else "green: leaving after the dwell"


def _emergency_stop(s: _Step) -> tuple[StateName, str]:
    why = s.emergency()
    if not s.stopped:
        return "EmergencyStop", why or s.prev.reason
    if why is not None:
        return "EmergencyStop", why
    if not s.dwell_ok:
        return "EmergencyStop", s.prev.reason
    if s.situation == "clear":
        if s.hold_ok:
            return _moving(s)
        return "EmergencyStop", f"stopped after emergency | {s.hold_text()}"
    if s.situation == "fail_safe":
        name, why = _fail_safe_stop(s)
    else:
        name, why = "YieldStop", s.why
    # Stopped short of the line: YieldStop creeps up to it (never in fail-safe).
    return ("YieldWait" if s.arrived(name) else name), why


_HANDLERS = {
    "Forward": _moving,
    "Follow": _moving,
    "YieldStop": _yield_stop,
    "YieldWait": _yield_wait,
    "StopLineStop": _stop_line_stop,
    "StopLineWait": _stop_line_wait,
    "TrafficLightStop": _traffic_light_stop,
    "TrafficLightWait": _traffic_light_wait,
    "EmergencyStop": _emergency_stop,
}


# -- longitudinal command ------------------------------------------------------------------


def _track(s: _Step, v_des: float) -> float:
    """New speed toward ``v_des``: ``max_accel`` up, jerk-limited ``max_decel`` down."""
    p, v, dt = s.p, s.speed, s.dt
    if v_des >= v:
        return min(v_des, v + p.max_accel * dt)
    a = min(p.max_decel, s.decel + p.max_jerk * dt)
    return max(v_des, v - a * dt)


def _approach(s: _Step, stop_point: float, cap: float) -> float:
    """New speed on the way to a standstill ``stop_point`` [m] ahead."""
    p, v, dt = s.p, s.speed, s.dt
    approach = math.sqrt(2.0 * p.brake_start_decel * max(stop_point, 0.0))
    if cap < approach and v > cap:
        return _track(s, cap)
    if v <= approach:
        return min(approach, cap, v + p.max_accel * dt)
    need = required_decel(v, s.decel, stop_point, p.max_decel, p.max_jerk)
    a = min(need, s.decel + p.max_jerk * dt)
    return max(0.0, v - a * dt)


def _command(s: _Step, name: StateName) -> tuple[float, float | None]:
    """Target speed and stop distance for ``name``."""
    p = s.p
    cap = min(p.cruise_speed, s.follow_cap())
    if name == "EmergencyStop":
        v = max(s.speed, s.measured)
        return max(0.0, v - p.max_emergency_decel * s.dt), v * v / (2.0 * p.max_emergency_decel)
    if name in ("Forward", "Follow"):
        gap = (
            None
            if s.leader is None or name == "Forward"
            else s.leader.gap - p.follow_standstill_gap
        )
        return _track(s, cap), gap
    point = s.stop_point(name)
    if s.situation == "fail_safe":
        cap = min(cap, s.speed)  # without a fresh decision ego never speeds up, not even to creep
    if name in WAIT_STATES:
        return _track(s, 0.0), point if point is not None else 0.0
    if point is None:  # a stop state without any stop point left: a comfortable stop
        point = s.speed * s.speed / (2.0 * p.brake_start_decel)
    return _approach(s, point, cap), point


def transition(
    state: FsmState, inputs: Inputs, params: FsmParams, now: float
) -> tuple[FsmState, Outputs]:
    """One step of the machine at pipeline time ``now`` [s] (never earlier than the last step)."""
    if state.stamp is not None:
        now = max(now, state.stamp)
    s = _Step(state, inputs, params, now)
    name, reason = _HANDLERS[state.name](s)
    reason = reason[:MAX_REASON]
    if name not in STOP_STATES and name != "EmergencyStop":
        s.virtual_stop = None
    speed, stop_distance = _command(s, name)
    decel = max(0.0, (s.speed - speed) / s.dt) if s.dt > 0 else s.decel
    commanded = params.max_emergency_decel if name == "EmergencyStop" and speed > 0.0 else decel
    since = state.since if name == state.name and state.stamp is not None else now
    new = replace(
        state,
        name=name,
        since=since,
        stamp=now,
        reason=reason,
        speed_cmd=speed,
        decel_cmd=decel,
        clear_since=s.clear_since,
        line_id=s.line_id,
        line_kind=s.line_kind,
        line_distance=s.line_distance,
        virtual_stop=s.virtual_stop,
        light_distance=s.light_distance,
        served_line=s.served_line,
    )
    out = Outputs(
        state=name,
        target_speed=speed,
        stop_distance=stop_distance,
        deceleration=commanded,
        since=since,
        reason=reason,
    )
    return new, out
