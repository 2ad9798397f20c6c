"""Parameters of the prediction service (defaults in prediction.yaml next to this file)."""

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from giveway.schemas.v1.common import MAX_MODES, MAX_TRAJECTORY_POINTS

DEFAULT_PARAMS = Path(__file__).with_name("prediction.yaml")


class PredictionParams(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    seed: int = Field(0, ge=0, description="seed of the particle filter's random generator [-]")
    particles: int = Field(50, ge=2, le=10_000, description="particles per track [-]")
    horizon: float = Field(10.0, gt=0.0, le=60.0, description="prediction time horizon [s]")
    time_step: float = Field(0.25, gt=0.0, le=5.0, description="spacing of trajectory points [s]")
    min_distance: float = Field(
        30.0, ge=0.0, description="lane sequences reach at least this far ahead [m]"
    )
    max_modes: int = Field(MAX_MODES, ge=1, le=MAX_MODES, description="modes per agent at most [-]")
    assoc_distance: float = Field(
        2.5, gt=0.0, description="agent-to-lane distance for association [m]"
    )
    assoc_heading: float = Field(
        0.8, gt=0.0, le=3.15, description="agent-to-lane heading difference [rad]"
    )
    max_candidate_lanes: int = Field(
        4, ge=1, le=16, description="lanes one agent is associated to at most [-]"
    )
    grid_cell: float = Field(5.0, gt=0.0, description="cell size of the lane spatial grid [m]")
    distance_bucket: float = Field(
        10.0, gt=0.0, description="granularity of cached lane-sequence lengths [m]"
    )
    forward_heading: float = Field(
        0.35, gt=0.0, description="|heading change| of a branch still called forward [rad]"
    )
    branch_heading_distance: float = Field(
        15.0, gt=0.0, description="distance into a branch to measure its heading change [m]"
    )
    sigma_pose: float = Field(
        0.8, gt=0.0, description="pose consistency: lateral distance scale [m]"
    )
    sigma_heading: float = Field(0.2, gt=0.0, description="heading consistency scale [rad]")
    sigma_speed: float = Field(0.8, gt=0.0, description="speed consistency scale [m/s]")
    sigma_accel: float = Field(1.5, gt=0.0, description="acceleration consistency scale [m/s^2]")
    speed_noise: float = Field(
        0.3, ge=0.0, description="process noise on particle speed per cycle [m/s]"
    )
    accel_noise: float = Field(
        0.3, ge=0.0, description="process noise on particle acceleration [m/s^2]"
    )
    relax_time: float = Field(
        1.0, gt=0.0, description="time a particle takes to reach its hypothesis' speed [s]"
    )
    max_accel: float = Field(3.0, gt=0.0, description="particle acceleration limit [m/s^2]")
    max_decel: float = Field(
        6.0, gt=0.0, description="particle and stop-mode deceleration limit [m/s^2]"
    )
    comfort_decel: float = Field(
        2.0, gt=0.0, description="deceleration drivers use towards curves and lines [m/s^2]"
    )
    max_lat_accel: float = Field(
        2.5, gt=0.0, description="lateral acceleration that sets curve speeds [m/s^2]"
    )
    signal_mismatch: float = Field(
        0.1,
        gt=0.0,
        le=1.0,
        description="likelihood factor per cycle of a mode whose next turn within "
        "signal_lookahead goes the other way than the agent's indicator; 1 ignores indicators [-]",
    )
    signal_lookahead: float = Field(
        40.0, ge=0.0, description="an indicator speaks of a turn starting this far ahead [m]"
    )
    rejuvenation: float = Field(
        0.1, ge=0.0, le=1.0, description="share of particles re-drawn uniformly per cycle [-]"
    )
    track_timeout: float = Field(
        2.0, gt=0.0, description="a track unseen this long is forgotten [s]"
    )
    max_yaw_rate: float = Field(
        0.8, gt=0.0, description="yaw rate limit of constant-turn-rate modes [rad/s]"
    )
    max_age: float = Field(
        1.0, gt=0.0, description="ObjectList older than the newest seen by this is stale [s]"
    )
    restart_gap: float = Field(
        5.0,
        gt=0.0,
        description="ObjectLists this much older than the newest, restart_confirm of them in "
        "order, are a restarted source: the tracks restart [s]",
    )
    restart_confirm: int = Field(
        3, ge=1, le=100, description="ObjectLists in order behind restart_gap that make a restart [-]"
    )
    publish_v1: bool = Field(
        False,
        description="also publish prediction/objects v1 (trajectories as 5-tuples) beside v2, "
        "for consumers not yet on v2 [-]",
    )

    @model_validator(mode="after")
    def _restart_beyond_stale(self) -> "PredictionParams":
        if self.restart_gap < self.max_age:
            raise ValueError(
                f"restart_gap ({self.restart_gap} s) must be at least max_age ({self.max_age} s): "
                "a restart is told from input that is merely stale by going back further"
            )
        return self

    @property
    def points(self) -> int:
        return min(int(round(self.horizon / self.time_step)) + 1, MAX_TRAJECTORY_POINTS)
