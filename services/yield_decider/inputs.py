"""One cycle's inputs, the memory the decision carries between cycles, and which inputs are
missing or stale (any of them makes the decision fail safe)."""

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field

from giveway.schemas import same_map
from giveway.schemas.v1 import EgoRoute, EgoState, MapLanes, StopLines
from giveway.schemas.v3 import PredictedObjects
from giveway.services.yield_decider.arrival import Arrivals
from giveway.services.yield_decider.memo import DeciderMemo
from giveway.services.yield_decider.params import DeciderParams


@dataclass(frozen=True)
class DeciderInputs:
    """One cycle's inputs; ``None`` means that input has not arrived (the decision fails safe)."""

    predictions: PredictedObjects
    ego: EgoState | None = None
    route: EgoRoute | None = None
    stop_lines: StopLines | None = None
    lanes: MapLanes | None = None


@dataclass(frozen=True)
class DeciderState:
    """What the decision remembers between cycles (hold-clear hysteresis, pass-judge latch),
    and the memo of the latched inputs' derived forms: carried from state to state, left out
    of comparisons (it changes no result). A fresh state starts a fresh memo."""

    stop_line: str | None = None
    last_kind: str | None = None
    last_collision: float | None = None  # pipeline time of the last cycle with a collision
    yield_to: tuple[int, ...] = ()
    committed: bool = False
    emergency_to: tuple[int, ...] = ()  # the agents of the last emergency Yield past this line's pass-judge line
    arrivals: Arrivals = Arrivals()  # who stopped when at an all-way stop
    memo: DeciderMemo = field(default_factory=DeciderMemo, compare=False, repr=False)


REQUIRED = ("ego/state", "ego/route", "map/stop_lines", "map/lanes")
PREDICTIONS = "prediction/objects"


def prediction_map_problem(predictions: PredictedObjects, lanes: MapLanes) -> str | None:
    """Why the predictions cannot be decided on with this map, or None: they must have been
    made on it. Without a map every agent is predicted at constant velocity, off every lane,
    and would be found to cross nothing: a decision on that would fail open."""
    ref = predictions.map
    if ref is None:
        return "the predictions were made without a map (the prediction has no map/lanes and stop lines yet)"
    if (ref.map_id, ref.content_hash) != (lanes.map_id, lanes.content_hash):
        return (
            f"the predictions were made on map {ref.map_id}/{ref.content_hash[:12]},"
            f" this decider has {lanes.map_id}/{lanes.content_hash[:12]}"
        )
    return None


def map_problem(
    *, route_lanes: Collection[str], lanes: Mapping[str, object], lanes_msg: MapLanes, stop_lines: StopLines
) -> str | None:
    """Why ego's route (``route_lanes``: its lanes from ego up to the planning horizon), the
    stop lines and the lanes do not make one map, or None. Stop lines of another map, or a
    route on lanes this map lacks (the route of a map that has not come yet, or of another
    one), would find no give-way line on the route: NoYieldArea, failing open."""
    if not same_map(stop_lines, lanes_msg):
        return (
            f"the stop lines are of map {stop_lines.map_id}/{stop_lines.content_hash[:12]}, the lanes of"
            f" {lanes_msg.map_id}/{lanes_msg.content_hash[:12]}"
        )
    unknown = sorted(lane for lane in route_lanes if lane not in lanes)
    if unknown:
        shown = ", ".join(unknown[:5]) + (f" and {len(unknown) - 5} more" if len(unknown) > 5 else "")
        return f"ego's route runs on lanes map {lanes_msg.map_id} does not have ({shown})"
    return None


def missing_inputs(
    inputs: DeciderInputs, params: DeciderParams, now: float
) -> tuple[list[str], str | None]:
    """Inputs that are absent or stale, and the reason for the fail-safe decision."""
    present = {
        "ego/state": inputs.ego is not None,
        "ego/route": inputs.route is not None,
        "map/stop_lines": inputs.stop_lines is not None,
        "map/lanes": inputs.lanes is not None,
    }
    missing = [name for name in REQUIRED if not present[name]]
    if missing:
        return missing, "missing " + ", ".join(missing)
    assert inputs.ego is not None and inputs.lanes is not None
    other_map = prediction_map_problem(inputs.predictions, inputs.lanes)
    if other_map is not None:
        return [PREDICTIONS], other_map
    age = now - inputs.ego.stamp
    if abs(age) > params.max_ego_age:
        return [
            "ego/state"
        ], f"ego state is {age:.3f} s from the prediction stamp (limit {params.max_ego_age} s)"
    return [], None
