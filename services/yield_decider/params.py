"""Parameters of the yield decider; defaults in yield_decider.yaml and the vehicle's YAML."""

import math
from pathlib import Path
from typing import ClassVar

from pydantic import Field, model_validator

from giveway.runtime.params import YamlParams, vehicle_field
from giveway.runtime.vehicle import VehicleParams
from giveway.schemas.v1 import StopLineKind

DEFAULT_PARAMS = Path(__file__).with_name("yield_decider.yaml")


class DeciderParams(YamlParams):
    defaults_file: ClassVar[Path] = DEFAULT_PARAMS
    vehicle_model: ClassVar[type[YamlParams] | None] = VehicleParams

    # -- yield area (paper 4.1) ---------------------------------------------------
    planning_horizon: float = Field(
        gt=0.0,
        le=2000.0,
        description="[m] along ego's route, a yield stop line further than this is ignored",
    )
    yield_kinds: list[StopLineKind] = Field(
        min_length=1,
        description="[-] stop-line kinds that make a give-way area (traffic lights never)",
    )
    conflict_zone_length: float = Field(
        gt=0.0,
        le=500.0,
        description=(
            "[m] route stretch after the stop line that is checked for conflicts; the area ends"
            " once ego is past it (or past the junction lanes, if longer)"
        ),
    )
    rear_distance: float = Field(
        ge=0.0,
        le=500.0,
        description="[m] route behind ego searched for behavioural intersects",
    )
    route_spacing: float = Field(
        gt=0.0,
        le=10.0,
        description="[m] ego's route is resampled to this waypoint spacing",
    )
    path_spacing: float = Field(
        gt=0.0,
        le=10.0,
        description="[m] predicted trajectories are densified to at most this point spacing",
    )
    agent_range: float = Field(
        gt=0.0,
        le=5000.0,
        description=(
            "[m] trajectory points further than this from ego end the path there (agents further"
            " away are not checked)"
        ),
    )
    max_path_length: float = Field(
        gt=0.0,
        le=10000.0,
        description="[m] a received trajectory is cut where its length from the first point exceeds this",
    )
    max_agent_speed: float = Field(
        gt=0.0,
        le=200.0,
        description=(
            "[m/s] a trajectory step faster than this (plus 1 m), or back in time, is physically"
            " impossible: the path ends before it"
        ),
    )
    max_route_offset: float = Field(
        gt=0.0,
        le=1000.0,
        description="[m] ego further than this from its own route: fail safe",
    )
    # -- filter 1: route followers (paper 4.2.1) ----------------------------------
    lane_assignment_threshold: float = Field(
        gt=0.0,
        le=20.0,
        description="[m] |b| of eq. (1) below this (and small Δθ): route follower",
    )
    max_yaw_deviation: float = Field(
        gt=0.0,
        le=math.pi / 2.0,
        description="[rad] |Δθ| of eq. (2) below this (and small |b|): route follower",
    )
    follower_lane_check: bool = Field(
        description=(
            "[-] a route follower must share a lane with the route: an agent whose associated"
            " lanes are all off ego's route is never one"
        ),
    )
    # -- filter 2: behavioural intersects (paper 4.2.2) ---------------------------
    intersect_distance: float = Field(
        gt=0.0,
        le=10.0,
        description="[m] a trajectory point this close to a route waypoint meets ego's route",
    )
    stop_line_tolerance: float = Field(
        ge=0.0,
        le=10.0,
        description="[m] a meeting point more than this before the stop line counts as 'before'",
    )
    # -- collision check (paper 4.3, eq. 4-5) -------------------------------------
    time_threshold: float = Field(
        gt=0.0,
        le=30.0,
        description=(
            "[s] t_thresh of eq. 5: an agent crossing ego's path that gets into the safety box"
            " less than this after ego is a collision"
        ),
    )
    lead_time_threshold: float = Field(
        gt=0.0,
        le=30.0,
        description=(
            "[s] an agent crossing ego's path that is in the safety box more than this before ego"
            " gets there has left it when ego arrives: no collision (time_threshold applies when"
            " it comes after)"
        ),
    )
    follow_time_threshold: float = Field(
        gt=0.0,
        le=30.0,
        description=(
            "[s] for a pair where the agent drives ego's way (heading within follow_heading;"
            " merging behind ego): a time gap below this after ego is a collision"
        ),
    )
    follow_lead_time_threshold: float = Field(
        gt=0.0,
        le=30.0,
        description=(
            "[s] for a pair where the agent drives ego's way and gets there first (ego merging"
            " behind it, ego's own following keeps the distance): a time gap below this is a collision"
        ),
    )
    follower_deceleration: float = Field(
        gt=0.0,
        le=10.0,
        description=(
            "[m/s²] a vehicle coming up behind ego faster than ego will be where it joins must"
            " shed the difference: the following window after ego grows by (v_agent − v_ego)² / (2"
            " · this · v_agent), the gap that braking takes"
        ),
    )
    follow_heading: float = Field(
        ge=0.0,
        le=math.pi / 2.0,
        description="[rad] an agent whose heading is within this of the route waypoint's drives ego's way",
    )
    lateral_safety: float = Field(
        ge=0.0,
        le=5.0,
        description="[m] lat_safety: the safety box is ego's width w + 2·lat_safety wide",
    )
    longitudinal_safety: float = Field(
        ge=0.0,
        le=20.0,
        description="[m] long_safety: the safety box is ego's length l + 2·long_safety long",
    )
    ego_acceleration: float = vehicle_field(
        "max_accel",
        gt=0.0,
        le=10.0,
        description="[m/s²] ego's time costs: it pulls away at this acceleration",
    )
    ego_start_delay: float = Field(
        ge=0.0,
        le=5.0,
        description=(
            "[s] while ego yields (and for what is left of it after the first Clear), its time"
            " costs start this much later: a Clear leaves the FSM's YieldStop/YieldWait only after"
            " its clear_hold, plus a cycle to reach the vehicle"
        ),
    )
    perception_latency: float = Field(
        ge=0.0,
        le=1.0,
        description=(
            "[s] how long after an object was seen its ObjectList reaches the pipeline (your"
            " perception's latency): the decision is on the world of the objects' stamp, ego acts"
            " on it this much later, so a yielding ego's time costs start ego_start_delay plus"
            " this later"
        ),
    )
    ego_max_speed: float = vehicle_field(
        "max_speed",
        gt=0.0,
        le=70.0,
        description="[m/s] ego's time costs: its speed never exceeds this nor a route lane's limit",
    )
    slow_agent_threshold: float = Field(
        ge=0.0,
        le=30.0,
        description="[m/s] agents slower than this are re-predicted along their mode's lanes (0: off)",
    )
    slow_agent_speed: float = Field(
        gt=0.0,
        le=30.0,
        description="[m/s] speed of a re-predicted slow agent (capped by its lane's speed limit)",
    )
    slow_agent_acceleration: float = Field(
        ge=0.0,
        le=10.0,
        description=(
            "[m/s²] a re-predicted slow agent pulls away at this up to its first lane's speed"
            " limit, never slower than slow_agent_speed (0: the authors' constant"
            " slow_agent_speed)"
        ),
    )
    slow_agent_stop_line_distance: float = Field(
        ge=0.0,
        le=100.0,
        description=(
            "[m] slow agents this close to a give-way line of their own lane keep their own"
            " prediction, unless a slow agent past its line stands in their corridor within"
            " blocked_distance, or ego's line gives way to that lane on ego's link"
            " (right_of_way_by_link, else right_of_way_lanes, where the map states them) (0: off)"
        ),
    )
    blocked_distance: float = Field(
        ge=0.0,
        le=100.0,
        description=(
            "[m] a slow agent with ego (or an agent standing for ego) less than this ahead in its"
            " corridor keeps its own prediction (0: off)"
        ),
    )
    blocked_lateral_margin: float = Field(
        ge=0.0,
        le=5.0,
        description="[m] added to each side of a slow agent's width for its corridor",
    )
    stop_mode_speed: float = Field(
        ge=0.0,
        le=30.0,
        description=(
            "[m/s] an agent faster than this may yet not stop at its line: its stop modes'"
            " probability counts for each of its other modes against min_mode_probability (0: a"
            " stop mode is always believed)"
        ),
    )
    min_mode_probability: float = Field(
        ge=0.0,
        le=1.0,
        description=(
            "[-] a colliding mode less likely than this is reported (no_conflict) but not yielded"
            " to (0: every mode counts)"
        ),
    )
    reprediction_horizon: float = Field(
        gt=0.0,
        le=30.0,
        description="[s] length of a slow agent's re-predicted path",
    )
    reprediction_step: float = Field(
        gt=0.0,
        le=5.0,
        description="[s] time step of a slow agent's re-predicted path",
    )
    # -- beyond the paper ---------------------------------------------------------
    hold_enabled: bool = Field(description="[-] hold-clear hysteresis on/off")
    clear_hold_time: float = Field(
        ge=0.0,
        le=30.0,
        description="[s] keep yielding until the check was clear this long",
    )
    pass_judge_enabled: bool = Field(description="[-] pass-judge line on/off")
    comfort_deceleration: float = vehicle_field(
        "comfort_decel",
        gt=0.0,
        le=10.0,
        description=(
            "[m/s²] a in the pass-judge distance v²/(2a) + v·t_delay; ego's braking before a"
            " lower limit in its time costs"
        ),
    )
    pass_judge_delay: float = Field(ge=0.0, le=5.0, description="[s] t_delay in the pass-judge distance")
    emergency_ttc: float = Field(
        ge=0.0,
        le=10.0,
        description="[s] a collision with TTC below this yields even when committed",
    )
    committed_min_speed: float = Field(
        ge=0.0,
        le=10.0,
        description=(
            "[m/s] a committed ego slower than this with its front before the line decides as if"
            " not committed (it can wait there)"
        ),
    )
    # -- all-way stops (arrival order) ----------------------------------------------
    all_way_stop_radius: float = Field(
        gt=0.0,
        le=200.0,
        description=(
            "[m] all_way_stop lines this close to ego's all_way_stop line belong to the same"
            " junction: the vehicles at them go in the order they stopped"
        ),
    )
    arrival_distance: float = Field(
        ge=0.0,
        le=20.0,
        description="[m] a vehicle whose front stands this close before its line has arrived at it",
    )
    standing_past_line: float = Field(
        ge=0.0,
        le=10.0,
        description=(
            "[m] at a stop or all_way_stop line, a standing vehicle whose front is up to this far"
            " past the line is still at the line (humans stop past it): it has arrived, and a"
            " standing ego there decides as before the line"
        ),
    )
    arrival_speed: float = Field(
        gt=0.0,
        le=5.0,
        description="[m/s] below this a vehicle at its line has stopped (arrived)",
    )
    arrival_tie: float = Field(
        ge=0.0,
        le=10.0,
        description=(
            "[s] vehicles that stopped within this of ego are a tie: one on ego's right goes"
            " first, the others after ego"
        ),
    )
    turn_wait_limit: float = Field(
        gt=0.0,
        le=120.0,
        description=(
            "[s] a vehicle whose turn at an all_way_stop came before ego's but that still stands"
            " this long after ego stopped is taken to wait at its line: ego goes"
        ),
    )
    stop_expected_deceleration: float = Field(
        gt=0.0,
        le=20.0,
        description=(
            "[m/s²] a vehicle coming to its all_way_stop line that can stop there braking at most"
            " this is expected to stop (not checked once ego has stopped first); a faster one is"
            " a violator, yielded to. Likewise one coming to a yield or stop line where it gives"
            " way to ego (own_line_give_way)"
        ),
    )
    own_line_give_way: bool = Field(
        description=(
            "[-] a mode through a yield or stop line of the agent's own where the map gives a lane of"
            " ego's route priority over the link it takes stands at that line while the agent can"
            " stop there braking at most stop_expected_deceleration (a car coming to a later"
            " entry of the roundabout ego drives round); false: every mode as predicted"
        ),
    )
    emergency_deceleration: float = vehicle_field(
        "emergency_decel",
        gt=0.0,
        le=15.0,
        description=(
            "[m/s²] a committed ego yields in an emergency only if braking at this still stops"
            " its front before the line"
        ),
    )
    perception_range: float | None = Field(
        gt=0.0,
        le=2000.0,
        description=(
            "[m] how far ego's perception sees: a priority vehicle could be unseen just beyond it on"
            " every priority lane of ego's line (null: off)"
        ),
    )
    edge_speed_factor: float = Field(
        gt=0.0,
        le=2.0,
        description="[-] such an unseen vehicle drives at the lanes' speed limit times this",
    )
    right_of_way_check: bool = Field(
        description="[-] cross-check VOIs against StopLine.right_of_way_lanes (reported in the reason)",
    )
    list_filtered_agents: bool = Field(
        description=(
            "[-] list in the decision's agents also those a filter removed (route followers, joins"
            " before the line, no intersection) with that filter as their verdict; false: they are"
            " counted by filter in omitted"
        ),
    )
    # -- node ---------------------------------------------------------------------
    max_ego_age: float = Field(
        gt=0.0,
        le=10.0,
        description="[s] ego state stamp further than this from the prediction stamp: fail safe",
    )
    restart_gap: float = Field(
        gt=0.0,
        le=600.0,
        description=(
            "[s] predictions stamped this much after the previous ones, or before them (a"
            " simulator's next episode, a replay, an outage; a source run again from an earlier"
            " time, which the prediction admits only once it goes on in order): the decision's"
            " memory (hold, pass-judge latch, start delay) restarts as at start-up (counted"
            " restarts)"
        ),
    )
    ego_sync_timeout: float = Field(
        ge=0.0,
        le=1.0,
        description=(
            "[s] predictions whose source_stamp is newer than the latest ego state (by at most"
            " max_ego_age, or by any amount when that one arrived within max_ego_age) wait this"
            " long (local monotonic clock) for the ego state of their instant; after it they are"
            " decided on the one there is (counted ego_sync_timeout)"
        ),
    )
    prediction_timeout: float = Field(
        gt=0.0,
        le=60.0,
        description="[s] no predictions for this long (monotonic clock): publish FailSafe",
    )
    failsafe_period: float = Field(
        gt=0.0,
        le=10.0,
        description="[s] period of the watchdog's FailSafe while predictions are missing",
    )

    @model_validator(mode="after")
    def _consistent(self) -> "DeciderParams":
        if "traffic_light" in self.yield_kinds:
            raise ValueError(
                "yield_kinds must not contain traffic_light: a signalised line is no give-way area"
            )
        if self.emergency_ttc > min(
            self.time_threshold, self.lead_time_threshold, self.follow_time_threshold, self.follow_lead_time_threshold
        ):
            raise ValueError(
                "emergency_ttc must not exceed time_threshold, lead_time_threshold, follow_time_threshold"
                " nor follow_lead_time_threshold"
            )
        return self

    @property
    def follow_heading_cos(self) -> float:
        """cos(follow_heading): a pair whose heading difference has a larger cosine is a following one."""
        return math.cos(self.follow_heading)

    def pass_judge_distance(self, speed: float) -> float:
        """[m] v²/(2a) + v·t_delay: closer to the line than this, ego cannot stop comfortably."""
        v = max(speed, 0.0)
        return v * v / (2.0 * self.comfort_deceleration) + v * self.pass_judge_delay
