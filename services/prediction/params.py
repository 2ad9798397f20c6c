"""Parameters of the prediction service (defaults in prediction.yaml next to this file)."""

from pathlib import Path
from typing import ClassVar

from pydantic import Field, model_validator

from giveway.runtime.params import YamlParams
from giveway.schemas.v1.common import MAX_MODES, MAX_TRAJECTORY_POINTS

DEFAULT_PARAMS = Path(__file__).with_name("prediction.yaml")


class PredictionParams(YamlParams):
    defaults_file: ClassVar[Path] = DEFAULT_PARAMS

    seed: int = Field(ge=0, description="[-] seed of the particle filter's random generator")
    particles: int = Field(ge=2, le=10_000, description="[count] particles per track")
    horizon: float = Field(gt=0.0, le=60.0, description="[s] time horizon of each trajectory")
    time_step: float = Field(gt=0.0, le=5.0, description="[s] spacing of trajectory points")
    min_distance: float = Field(ge=0.0, description="[m] lane sequences reach at least this far ahead")
    max_modes: int = Field(ge=1, le=MAX_MODES, description="[count] modes per agent at most")
    assoc_distance: float = Field(gt=0.0, description="[m] agent-to-lane distance for association")
    assoc_heading: float = Field(
        gt=0.0, le=3.15, description="[rad] agent-to-lane heading difference for association"
    )
    max_candidate_lanes: int = Field(
        ge=1, le=16, description="[count] lanes one agent is associated to at most"
    )
    grid_cell: float = Field(gt=0.0, description="[m] cell size of the lane spatial grid")
    distance_bucket: float = Field(gt=0.0, description="[m] granularity of cached lane-sequence lengths")
    forward_heading: float = Field(
        gt=0.0, description="[rad] |heading change| of a branch still called forward"
    )
    branch_heading_distance: float = Field(
        gt=0.0, description="[m] distance into a branch at which its heading change is read"
    )
    sigma_pose: float = Field(gt=0.0, description="[m] pose consistency: lateral distance scale")
    sigma_heading: float = Field(gt=0.0, description="[rad] heading consistency scale")
    sigma_speed: float = Field(gt=0.0, description="[m/s] speed consistency scale")
    sigma_accel: float = Field(gt=0.0, description="[m/s²] acceleration consistency scale")
    speed_noise: float = Field(ge=0.0, description="[m/s] process noise on particle speed per cycle")
    accel_noise: float = Field(ge=0.0, description="[m/s²] process noise on particle acceleration")
    relax_time: float = Field(gt=0.0, description="[s] time a particle takes to reach its hypothesis' speed")
    max_accel: float = Field(gt=0.0, description="[m/s²] particle acceleration limit")
    max_decel: float = Field(gt=0.0, description="[m/s²] particle and stop-mode deceleration limit")
    comfort_decel: float = Field(
        gt=0.0, description="[m/s²] deceleration drivers use towards curves and lines"
    )
    max_lat_accel: float = Field(
        gt=0.0, description="[m/s²] lateral acceleration a that sets curve speeds √(a/κ)"
    )
    signal_mismatch: float = Field(
        gt=0.0,
        le=1.0,
        description="[-] likelihood factor per cycle of a mode whose next turn within signal_lookahead"
        " goes the other way than the agent's indicator; 1 ignores indicators",
    )
    signal_lookahead: float = Field(
        ge=0.0, description="[m] an indicator speaks of a turn starting this far ahead"
    )
    rejuvenation: float = Field(
        ge=0.0, le=1.0, description="[-] share of particles re-drawn uniformly per cycle"
    )
    track_timeout: float = Field(gt=0.0, description="[s] a track unseen this long is forgotten")
    max_yaw_rate: float = Field(gt=0.0, description="[rad/s] yaw rate limit of constant-turn-rate modes")
    max_age: float = Field(
        gt=0.0,
        description="[s] an ObjectList older than the newest seen by this is stale; no ObjectList"
        " for this long marks the input stale",
    )
    restart_gap: float = Field(
        gt=0.0,
        description="[s] ObjectLists this much older than the newest, restart_confirm of them in order,"
        " are a restarted source: the tracks restart",
    )
    restart_confirm: int = Field(
        ge=1, le=100, description="[count] ObjectLists in order behind restart_gap that make a restart"
    )
    publish_v1: bool = Field(
        description="[-] also publish prediction/objects v1 (trajectories as 5-tuples) beside v3,"
        " for consumers not yet on v3",
    )
    publish_v2: bool = Field(
        description="[-] also publish prediction/objects v2 (a map per agent and mode) beside v3,"
        " for consumers not yet on v3",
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
