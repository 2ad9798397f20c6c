"""The yield decision: a closed set of tagged variants that say why ego yields.

The vehicles of interest (agents that no filter removed) appear in ``agents`` with the
numbers of the collision check (paper eq. 4-5), so a person can see why ego stopped. The
agents a filter removed (paper 4.2.1 route followers, 4.2.2 behavioural intersects) are
counted by filter in ``omitted`` (since v1.1), or listed in ``agents`` with that filter as
their verdict where the producer is asked to list them (the decider's
``list_filtered_agents``); a v1.0 producer listed every agent. Agents taken to give way to
ego at a line of their own are named in ``giving_way`` (since v1.2).
"""

from typing import Annotated, Literal

from pydantic import Field

from giveway.schemas.v1.common import (
    MAX_AGENTS,
    MAX_MODES,
    Finite,
    Identifier,
    Message,
    NonNegMeters,
    Seconds,
)
from giveway.schemas.v1.map import StopLineKind
from giveway.schemas.v1.prediction import ModeKind

Verdict = Literal[
    "route_follower",  # filter 1: leads/trails ego on ego's route
    "enters_before_stop_line",  # filter 2: joins ego's route before the yield stop line
    "no_intersection",  # no mode meets ego's route
    "no_conflict",  # VOI, but the TTC / safety-box check found no collision
    "collision",  # VOI whose predicted path collides with ego's: ego yields to it
]


class AgentVerdict(Message):
    track_id: Annotated[int, Field(ge=0)]
    verdict: Verdict
    lateral_offset: Finite | None = Field(default=None, description="[m] b of eq. (1) w.r.t. ego's route")
    heading_difference: Finite | None = Field(default=None, description="[rad] Δθ of eq. (2)")
    mode_index: Annotated[int, Field(ge=0)] | None = None
    mode_kind: ModeKind | None = None
    probability: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    ttc: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] | None = Field(
        default=None, description="[s] |t_n - t'_n|"
    )
    lateral_gap: Finite | None = Field(default=None, description="[m] agent to ego box, ego frame")
    longitudinal_gap: Finite | None = Field(default=None, description="[m] agent to ego box, ego frame")
    conflict_arc_length: NonNegMeters | None = Field(default=None, description="[m] along ego's route")


FilteredVerdict = Literal["route_follower", "enters_before_stop_line", "no_intersection"]


class GivingWay(Message):
    """An agent taken to give way to ego at a line of its own (since v1.2): the map gives a
    lane of ego's route priority over the link its modes ``modes`` take there, and it can
    still stop at that line; those modes stand at the line in the collision check."""

    track_id: Annotated[int, Field(ge=0)]
    stop_line: Identifier
    modes: Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1, max_length=MAX_MODES)]
    deceleration: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = Field(
        description="[m/s²] what stopping with its front at the line takes"
    )


class _WithAgents(Message):
    agents: Annotated[list[AgentVerdict], Field(max_length=MAX_AGENTS)] = []
    omitted: dict[FilteredVerdict, Annotated[int, Field(ge=1, le=MAX_AGENTS)]] = Field(
        default_factory=dict,
        description="[agents] removed by a filter and not listed in agents, counted by verdict (since v1.1)",
    )
    giving_way: Annotated[list[GivingWay], Field(max_length=MAX_AGENTS)] = Field(
        default_factory=list,
        description="agents whose modes through a line of their own stand there: they give way to ego (since v1.2)",
    )


class NoYieldArea(_WithAgents):
    kind: Literal["no_yield_area"] = "no_yield_area"
    horizon: NonNegMeters = Field(description="[m] searched along ego's route")


DISTANCE_TO_STOP_LINE = (
    "[m] along ego's route from ego's FRONT bumper (EgoState.pose is the centre) to the line,"
    " negative once the front is past it"
)


class Clear(_WithAgents):
    kind: Literal["clear"] = "clear"
    stop_line: Identifier
    stop_line_kind: StopLineKind = "yield"
    distance_to_stop_line: Finite = Field(description=DISTANCE_TO_STOP_LINE)


class Yield(_WithAgents):
    kind: Literal["yield"] = "yield"
    stop_line: Identifier
    stop_line_kind: StopLineKind = "yield"
    distance_to_stop_line: Finite = Field(description=DISTANCE_TO_STOP_LINE)
    yield_to: Annotated[list[int], Field(max_length=MAX_AGENTS)] = Field(description="track ids ego yields to")
    min_ttc: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] | None = None
    held: bool = Field(default=False, description="no collision now, still yielding for the clear-hold time")
    reason: Annotated[str, Field(max_length=500)]


class Committed(_WithAgents):
    """Ego is past the pass-judge line: it cannot stop comfortably before the stop line."""

    kind: Literal["committed"] = "committed"
    stop_line: Identifier
    stop_line_kind: StopLineKind = "yield"
    distance_to_stop_line: Finite = Field(description=DISTANCE_TO_STOP_LINE)
    pass_judge_distance: NonNegMeters = Field(description="[m] v²/(2a) + v·t_delay")


class FailSafe(_WithAgents):
    kind: Literal["fail_safe"] = "fail_safe"
    reason: Annotated[str, Field(min_length=1, max_length=500)]
    missing_inputs: Annotated[list[Identifier], Field(max_length=16)] = []
    stop_line: Identifier | None = None
    distance_to_stop_line: Finite | None = Field(default=None, description=DISTANCE_TO_STOP_LINE)


DecisionVariant = Annotated[NoYieldArea | Clear | Yield | Committed | FailSafe, Field(discriminator="kind")]


class Leader(Message):
    """The nearest route follower ahead of ego (paper 4.2.1: handled by Follow, not by yielding)."""

    track_id: Annotated[int, Field(ge=0)]
    gap: Finite = Field(description="[m] bumper to bumper along ego's route")
    speed: Finite = Field(description="[m/s] along ego's route")


class YieldDecision(Message):
    stamp: Seconds
    source_stamp: Seconds = Field(description="stamp of the ObjectList behind the predictions")
    source_seq: Annotated[int, Field(ge=0)] = Field(description="seq of that ObjectList")
    decision: DecisionVariant
    leader: Leader | None = None
