"""The state handlers: each returns the next state's name and reason.

OpenPlanner's behaviour states (paper Figure 2: Forward, Follow, StopLineStop/Wait,
TrafficLightStop/Wait, Emergency) extended with the paper's YieldStop (decelerate to
zero at the yield stop line) and YieldWait (stopped, the yield condition persists).

Flicker (the authors fixed YieldStop -> Follow -> Forward -> YieldStop oscillation):
a stop or wait state is left only after ``min_stop_dwell`` in it *and* ``clear_hold``
of uninterrupted clear decisions, so a decision alternating every cycle keeps ego stopped.
"""

from giveway.schemas.v1.behavior import StateName
from giveway.services.fsm.step import Step
from giveway.services.fsm.types import STOP_SIGN_KINDS


def _moving(s: Step) -> tuple[StateName, str]:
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


def _fail_safe_stop(s: Step) -> tuple[StateName, str]:
    point = s.line_stop_point()
    if point is not None and s.reachable(point):
        s.virtual_stop = None
        return "YieldStop", f"{s.why}; stop at line {s.line_id}"
    if s.virtual_stop is None:
        v = max(s.speed, s.measured)
        s.virtual_stop = v * v / (2.0 * s.p.brake_start_decel)
    return "YieldStop", f"{s.why}; no reachable stop line: comfortable stop"


def _yield_stop(s: Step) -> tuple[StateName, str]:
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


def _yield_wait(s: Step) -> tuple[StateName, str]:
    if s.situation == "clear":
        if s.hold_ok and s.dwell_ok:
            return _moving(s)
        return "YieldWait", f"{s.prev.reason.split(' | ')[0]} | {s.hold_text()}"
    return "YieldWait", s.why


def _stop_line_stop(s: Step) -> tuple[StateName, str]:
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


def _stop_line_wait(s: Step) -> tuple[StateName, str]:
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


def _traffic_light_stop(s: Step) -> tuple[StateName, str]:
    if (why := s.emergency()) is not None:
        return "EmergencyStop", why
    if s.inputs.traffic_light_red is False and s.dwell_ok:
        return _moving(s)
    if s.arrived("TrafficLightStop") and s.dwell_ok:
        return "TrafficLightWait", "stopped at a red traffic light"
    return "TrafficLightStop", _light_text(s)


def _traffic_light_wait(s: Step) -> tuple[StateName, str]:
    if s.inputs.traffic_light_red is False and s.dwell_ok:
        return _moving(s)
    return "TrafficLightWait", _light_text(s)


def _light_text(s: Step) -> str:
    if s.inputs.traffic_light_red is None:
        return "traffic light state unknown: treated as red"
    return "red traffic light" if s.inputs.traffic_light_red else "green: leaving after the dwell"


def _emergency_stop(s: Step) -> tuple[StateName, str]:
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


HANDLERS = {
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
