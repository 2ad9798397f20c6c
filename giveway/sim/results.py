"""What an episode leaves: the referee's verdict (Result, one row of the eval's JSON) and
the Trace the bird's-eye plot draws."""

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class Trace:
    """What the bird's-eye plot needs: ego's track, the others' tracks, where ego yielded."""

    ego_xy: list[tuple[float, float]] = field(default_factory=list)
    yield_points: list[tuple[float, float, str]] = field(default_factory=list)
    others: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    route_lanes: list[str] = field(default_factory=list)


@dataclass
class Result:
    policy: str
    scenario: str
    episode_seed: int
    success: bool
    collision: bool
    collision_events: int
    conflicts: int
    min_ttc: float | None
    max_drac: float | None
    min_pet: float | None
    disturbances: int
    deadlock: bool
    unnecessary_stops: int
    time_through_s: float | None
    stale_steps: int
    steps: int
    ego_depart: float
    density: float | None
    note: str = ""
    disturbed: list[str] = field(
        default_factory=list
    )  # "vehicle@time:accel (speed, leader and gap)" of each disturbed priority vehicle

    def verdict(self) -> dict[str, Any]:
        return asdict(self)
