"""One call of the machine as it sees the world: speeds resynced to the measurement, the
stop line, virtual stop point and traffic light dead-reckoned to now, the decision
classified (clear / yield / fail-safe), and the predicates the state handlers ask."""

import math

from giveway.services.fsm.params import FsmParams
from giveway.services.fsm.stopping import stopping_distance
from giveway.services.fsm.types import FsmState, Inputs, Situation


class Step:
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

        self.situation, self.why = classify(inputs)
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


def classify(inputs: Inputs) -> tuple[Situation, str]:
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
