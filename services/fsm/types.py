"""The state machine's interface: the decision and inputs it reads, the outputs it gives,
the state it remembers between calls, and the state names grouped by role."""

from dataclasses import dataclass
from typing import Literal

from giveway.schemas.v1.behavior import StateName

DecisionKind = Literal["no_yield_area", "clear", "yield", "committed", "fail_safe"]
Situation = Literal["clear", "yield", "fail_safe"]

STOP_STATES: frozenset[str] = frozenset({"YieldStop", "StopLineStop", "TrafficLightStop"})
WAIT_STATES: frozenset[str] = frozenset({"YieldWait", "StopLineWait", "TrafficLightWait"})
STOP_SIGN_KINDS: frozenset[str] = frozenset({"stop", "all_way_stop"})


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
