"""Parameters of the behaviour state machine; defaults in fsm.yaml and the vehicle's YAML."""

from pathlib import Path
from typing import ClassVar

from pydantic import Field, model_validator

from giveway.runtime.params import YamlParams, vehicle_field
from giveway.runtime.vehicle import VehicleParams

DEFAULT_PARAMS = Path(__file__).with_name("fsm.yaml")


class FsmParams(YamlParams):
    defaults_file: ClassVar[Path] = DEFAULT_PARAMS
    vehicle_model: ClassVar[type[YamlParams] | None] = VehicleParams

    # -- speed profile -----------------------------------------------------------
    cruise_speed: float = vehicle_field(
        "max_speed",
        gt=0.0,
        le=60.0,
        description="[m/s] speed in Forward (the decision carries no lane limit)",
    )
    max_accel: float = vehicle_field(
        "max_accel",
        gt=0.0,
        le=5.0,
        description="[m/s²] comfortable acceleration",
    )
    max_decel: float = vehicle_field(
        "comfort_decel",
        gt=0.0,
        le=5.0,
        description="[m/s²] comfortable deceleration limit, all states but EmergencyStop",
    )
    brake_start_decel: float = Field(
        gt=0.0,
        le=5.0,
        description="[m/s²] deceleration at which braking for a stop point begins; comfortable stops",
    )
    max_jerk: float = vehicle_field(
        "max_jerk",
        gt=0.0,
        le=20.0,
        description="[m/s³] limit on how fast the commanded deceleration grows",
    )
    max_emergency_decel: float = vehicle_field(
        "emergency_decel",
        gt=0.0,
        le=12.0,
        description="[m/s²] hard braking in EmergencyStop",
    )
    speed_resync: float = Field(
        gt=0.0,
        le=10.0,
        description=(
            "[m/s] measured and commanded speed further apart than this: the profile restarts"
            " from the measured speed"
        ),
    )
    # -- stop points --------------------------------------------------------------
    stop_margin: float = Field(
        ge=0.0,
        le=10.0,
        description="[m] ego's front bumper stops this far before the stop line",
    )
    overshoot_tolerance: float = Field(
        ge=0.0,
        le=5.0,
        description=(
            "[m] a stop point this far inside the comfortable stopping distance still counts as reachable"
        ),
    )
    stop_check_distance: float = Field(
        ge=0.0,
        le=20.0,
        description="[m] stopped within this of the stop point counts as arrived (Stop → Wait)",
    )
    stopped_speed: float = Field(gt=0.0, le=1.0, description="[m/s] below this ego counts as stopped")
    # -- hysteresis ---------------------------------------------------------------
    clear_hold: float = Field(
        ge=0.0,
        le=10.0,
        description="[s] the decision must stay clear this long before a stop state is left",
    )
    min_stop_dwell: float = Field(
        ge=0.0,
        le=10.0,
        description="[s] minimum time in a stop or wait state before leaving it",
    )
    stop_line_wait: float = Field(
        ge=0.0,
        le=30.0,
        description="[s] minimum standstill at a stop / all_way_stop line",
    )
    # -- Follow -------------------------------------------------------------------
    follow_time_gap: float = Field(gt=0.0, le=10.0, description="[s] desired time gap to the leader")
    follow_standstill_gap: float = Field(
        gt=0.0,
        le=20.0,
        description="[m] desired bumper-to-bumper gap at standstill",
    )
    follow_hysteresis: float = Field(
        ge=0.0,
        le=50.0,
        description="[m] extra gap before Follow is left for Forward",
    )
    emergency_gap: float = Field(
        gt=0.0,
        le=10.0,
        description="[m] leader closer than this while ego moves: EmergencyStop",
    )
    # -- node ---------------------------------------------------------------------
    heartbeat_rate: float = Field(
        gt=0.0,
        le=100.0,
        description="[Hz] BehaviorState republished at this rate besides once per decision",
    )
    decision_timeout: float = Field(
        gt=0.0,
        le=10.0,
        description="[s] no decision for this long (local monotonic clock): stale, stop",
    )
    ego_timeout: float = Field(
        gt=0.0,
        le=10.0,
        description="[s] no EgoState for this long (local monotonic clock): stale, stop",
    )
    restart_gap: float = Field(
        gt=0.0,
        le=600.0,
        description=(
            "[s] an input (EgoState or decision) stamped this much after every earlier one, or a"
            " decision stamped this much before them (a simulator's next episode, a replay; an"
            " EgoState back in time, maybe a stray, does not; nor does the FailSafe of a decider that"
            " has had no predictions since it started, `source_stamp` 0 and `source_seq` 0, whose"
            " stamp is its silence since start-up): the machine restarts as at start-up"
            " (counted restarts; the first input after start-up is one)"
        ),
    )
    ego_sync_timeout: float = Field(
        ge=0.0,
        le=1.0,
        description=(
            "[s] a decision whose source_stamp is newer than the latest EgoState (by at most"
            " ego_timeout, or by any amount while EgoState arrives) waits this long (local"
            " monotonic clock) for the EgoState of its instant; then it steps on the one there is"
            " (counted ego_sync_timeout)"
        ),
    )

    @model_validator(mode="after")
    def _consistent(self) -> "FsmParams":
        if self.brake_start_decel > self.max_decel:
            raise ValueError("brake_start_decel must not exceed max_decel (no headroom for the jerk ramp)")
        if self.max_emergency_decel < self.max_decel:
            raise ValueError("max_emergency_decel must be at least max_decel")
        if self.emergency_gap >= self.follow_standstill_gap:
            raise ValueError("emergency_gap must be below follow_standstill_gap")
        return self

    @property
    def follow_distance(self) -> float:
        """[m] a leader closer than this limits ego below cruise speed (the Follow state)."""
        return self.follow_standstill_gap + self.follow_time_gap * self.cruise_speed
