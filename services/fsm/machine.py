"""The behaviour state machine, pure: ``transition(state, inputs, params, now)``.

Each call dead-reckons what it knows to ``now`` (``step``), lets the current state's
handler pick the next state (``states``), then commands the speed toward that state's
stop point (``speed_profile``) and returns the new memory with the outputs.
"""

from dataclasses import replace

from giveway.services.fsm.params import FsmParams
from giveway.services.fsm.speed_profile import command
from giveway.services.fsm.states import HANDLERS
from giveway.services.fsm.step import Step
from giveway.services.fsm.types import STOP_STATES, FsmState, Inputs, Outputs

MAX_REASON = 500


def transition(
    state: FsmState, inputs: Inputs, params: FsmParams, now: float
) -> tuple[FsmState, Outputs]:
    """One step of the machine at pipeline time ``now`` [s] (never earlier than the last step)."""
    if state.stamp is not None:
        now = max(now, state.stamp)
    s = Step(state, inputs, params, now)
    name, reason = HANDLERS[state.name](s)
    reason = reason[:MAX_REASON]
    if name not in STOP_STATES and name != "EmergencyStop":
        s.virtual_stop = None
    speed, stop_distance = command(s, name)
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
