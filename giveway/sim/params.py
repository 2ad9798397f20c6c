"""Parameters of the closed loop: bridge, referee, baselines, noise (defaults in sim.yaml)."""

from pathlib import Path
from typing import ClassVar

from pydantic import Field

from giveway.runtime.params import YamlParams, load_params, vehicle_field
from giveway.runtime.vehicle import VehicleParams

DEFAULT_PARAMS = Path(__file__).with_name("sim.yaml")


class _SimSection(YamlParams):
    defaults_file: ClassVar[Path] = DEFAULT_PARAMS
    vehicle_model: ClassVar[type[YamlParams] | None] = VehicleParams


class BridgeParams(_SimSection):
    defaults_at: ClassVar[tuple[str, ...]] = ("bridge",)

    step_length: float = Field(gt=0.0, le=1.0, description="[s] SUMO step")
    lockstep_timeout: float = Field(
        gt=0.0,
        description="[s] wall time to wait for the FSM's answer to a step before counting it stale",
    )
    startup_timeout: float = Field(
        gt=0.0, description="[s] wall time for the pipeline to answer its first step"
    )
    stale_brake_decel: float = Field(gt=0.0, description="[m/s²] ego's braking while the pipeline is silent")
    stop_decel: float = vehicle_field(
        "comfort_decel", gt=0.0, description="[m/s²] used to turn a stop distance into a speed cap"
    )
    speed_mode: int = Field(
        ge=0,
        le=63,
        description="[-] SUMO speed mode of a bridge-driven ego: safe speed, accel/decel limits,"
        " no right of way",
    )
    max_episode_s: float = Field(
        gt=0.0, description="[s] simulated time after ego's departure before giving up"
    )
    fov_range: float = Field(gt=0.0, description="[m] objects farther from ego are not reported")
    stamp_gap: float = Field(
        ge=0.0,
        description="[s] pipeline-time gap between episodes on one bus (old tracks expire)",
    )


class RefereeParams(_SimSection):
    defaults_at: ClassVar[tuple[str, ...]] = ("referee",)

    ttc_threshold: float = Field(gt=0.0, description="[s] SSM minTTC below this is a conflict")
    drac_threshold: float = Field(gt=0.0, description="[m/s²] SSM maxDRAC above this is a conflict")
    pet_threshold: float = Field(gt=0.0, description="[s] SSM PET below this is a conflict")
    disturb_decel: float = Field(
        gt=0.0, description="[m/s²] braking of a priority vehicle that counts as disturbed"
    )
    disturb_range: float = Field(
        gt=0.0, description="[m] priority vehicles this close to the junction are watched"
    )
    disturb_headway: float = Field(
        gt=0.0,
        description=(
            "[s] a vehicle following ego brakes because of ego only within this time gap"
            " (or closing in on ego faster than disturb_decel sheds beyond it)"
        ),
    )
    area_exit_distance: float = Field(
        ge=0.0, description="[m] past the junction exit ego still occupies the area"
    )
    deadlock_s: float = Field(gt=0.0, description="[s] ego not arrived this long after departure = deadlock")
    stopped_speed: float = Field(gt=0.0, description="[m/s] below this ego counts as stopped")
    stop_zone: float = Field(gt=0.0, description="[m] before a yield stop line where a stop is judged")
    critical_gap: float = Field(gt=0.0, description="[s] a priority vehicle closer in time justifies a stop")


class BaselineParams(_SimSection):
    defaults_at: ClassVar[tuple[str, ...]] = ("baselines",)

    always_stop_wait: float = Field(
        ge=0.0, description="[s] always-stop waits this long at the line, then goes"
    )
    comfort_decel: float = vehicle_field(
        "comfort_decel", gt=0.0, description="[m/s²] baselines brake this hard for a stop line"
    )


class NoiseProfile(_SimSection):
    """A perception noise profile; what it leaves out is the profile ``none``'s."""

    defaults_at: ClassVar[tuple[str, ...]] = ("noise", "none")

    position_sigma: float = Field(ge=0.0, description="[m] Gaussian noise on x and y")
    heading_sigma: float = Field(ge=0.0, description="[rad] Gaussian noise on yaw")
    speed_sigma: float = Field(ge=0.0, description="[m/s] Gaussian noise on speed")
    miss_probability: float = Field(
        ge=0.0, le=1.0, description="[-] chance an object is dropped from one ObjectList"
    )
    signal_miss_probability: float = Field(
        ge=0.0,
        le=1.0,
        description="[-] chance an object's turn signal is not read in one ObjectList (sent as unknown)",
    )
    range: float | None = Field(gt=0.0, description="[m] field of view; null: bridge.fov_range")
    latency: float = Field(ge=0.0, description="[s] objects are published this much after they were seen")
    ghost_rate: float = Field(
        ge=0.0,
        description="[1/s] ghost objects (where there is none) appearing per second, anywhere in the field of view",
    )
    ghost_duration: float = Field(gt=0.0, description="[s] how long a ghost object stays in the ObjectLists")
    ghost_max_speed: float = Field(
        ge=0.0, le=99.0, description="[m/s] a ghost moves straight at a speed drawn uniformly up to this"
    )


class SimParams(_SimSection):
    bridge: BridgeParams = Field(description="[-] how the bridge drives SUMO and ego")
    referee: RefereeParams = Field(description="[-] what the referee judges")
    baselines: BaselineParams = Field(description="[-] the policies without a pipeline")
    noise: dict[str, NoiseProfile] = Field(description="[-] named perception noise profiles")

    def noise_profile(self, name: str) -> NoiseProfile:
        """The noise profile ``name``; a ValueError naming the known ones if there is none."""
        if name not in self.noise:
            raise ValueError(f"unknown noise profile {name!r}; known: {sorted(self.noise)}")
        return self.noise[name]


def load(path: str | Path | None = None, overrides: list[str] | None = None) -> SimParams:
    """sim.yaml, the user's file ``path`` merged over it, then ``overrides``."""
    return load_params(SimParams, path, overrides)
