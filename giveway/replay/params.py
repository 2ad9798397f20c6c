"""Parameters of `giveway replay` (defaults in replay.yaml). Ego's limits are the closed
loop's (giveway/sim/closed_loop.yaml's vehicle section over giveway/runtime/vehicle.yaml), the
lockstep's timeouts the bridge's (giveway/sim/sim.yaml)."""

from pathlib import Path
from typing import ClassVar

from pydantic import Field

from giveway.runtime.params import YamlParams, load_params


class ReplayParams(YamlParams):
    defaults_file: ClassVar[Path] = Path(__file__).with_name("replay.yaml")

    step_length: float = Field(gt=0.0, le=1.0, description="[s] one lockstep step: the recording's frame period")
    match_distance: float = Field(gt=0.0, description="[m] a track's state farther from every lane is off the map")
    match_heading: float = Field(
        gt=0.0, le=3.1416, description="[rad] a lane whose heading differs more is not the track's"
    )
    stopped_speed: float = Field(ge=0.0, description="[m/s] at or below: standing, for the collision kinds")
    stop_speed: float = Field(gt=0.0, description="[m/s] below this before a stop line counts as stopped")
    stop_window: float = Field(
        gt=0.0, description="[m] before a stop line where the stop must happen (ego's front bumper in it)"
    )
    past_line: float = Field(
        ge=0.0, description="[m] a vehicle standing with its front up to this past an all-way-stop line is at it"
    )
    arrival_tie: float = Field(
        ge=0.0, description="[s] at an all-way stop, vehicles that stood within this of ego arrived together"
    )
    junction_radius: float = Field(
        gt=0.0, description="[m] all-way-stop lines this close to ego's are the same junction's"
    )
    pet_threshold: float = Field(
        gt=0.0, description="[s] a post-encroachment time below this with a priority vehicle is a near miss"
    )
    deadlock_after: float = Field(
        gt=0.0, description="[s] ego not through this long after the human was: a deadlock"
    )


def load(path: str | Path | None = None, overrides: list[str] | None = None) -> ReplayParams:
    return load_params(ReplayParams, path, overrides)
