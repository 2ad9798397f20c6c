"""What an evaluator of the two checks takes and returns: filter 1 (route followers, paper
eq. 1-2) over the agents, and filter 2 (behavioural intersects) with the collision check
(eq. 4-5) over the agent paths. The vectorised evaluator and the reference loops both
implement it and plug into ``core.decide_with``."""

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

from giveway.schemas.v3 import PredictedAgent
from giveway.services.yield_decider.agent_paths import Path
from giveway.services.yield_decider.area import Area
from giveway.services.yield_decider.params import DeciderParams
from giveway.services.yield_decider.route_frame import RouteFrame
from giveway.services.yield_decider.timing import EgoView


# FollowerResult and PathResult are built per agent or per mode every cycle: named tuples,
# as they construct several times faster than frozen dataclasses.
class FollowerResult(NamedTuple):
    """Filter 1 for one agent (paper eq. 1-2)."""

    follower: bool
    b: float | None  # None when the route runs along the agent's y axis (no intercept)
    dtheta: float
    s_along: float  # [m] the agent's position along the route


class PathResult(NamedTuple):
    """Filter 2 and the collision check for one path."""

    status: str  # "none" (never meets the route), "before" (meets it before the line), "voi"
    in_box: bool = False  # some pair of waypoint and path point fell inside the safety box
    collision: bool = False
    ttc: float | None = None
    lateral_gap: float | None = None
    longitudinal_gap: float | None = None
    conflict_s: float | None = None  # [m] first route arc length of a (colliding, else in-box) pair


# an agent further than ``agent_range`` from ego: not a follower, and not checked
OUT_OF_RANGE = FollowerResult(False, None, math.nan, -math.inf)

FollowerFn = Callable[[RouteFrame, Sequence[PredictedAgent], DeciderParams], list[FollowerResult]]
PathFn = Callable[[RouteFrame, EgoView, Area, Sequence[Path], DeciderParams], list[PathResult]]
