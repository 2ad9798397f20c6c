"""The edge of perception: an on-ramp merge whose main road runs out of sight. A priority
vehicle could be just beyond ``perception_range``; ego waits while it could come too soon,
and nothing changes where the range is unset, the junction is itself out of sight, or the
line names no priority lanes."""

import pytest

from giveway.runtime.params import load_params
from giveway.schemas.v1 import Lane
from giveway.services.yield_decider import core
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.testing import decider_scenes as scenes

P = load_params(DeciderParams, DEFAULT_PARAMS)


def merge(*, ego_x: float = -6.0, speed: float = 0.0, right_of_way=("m0", "m1")) -> scenes.Scene:
    """A ramp meeting a 120 km/h road at (0, 0); the road before the merge is two lanes
    m0 (-400..-250 m) and m1 (-250..0 m), ego on the ramp at ``ego_x``."""
    lanes = {
        "m0": scenes.lane("m0", scenes.straight((-400.0, 0.0), (-250.0, 0.0)), speed_limit=33.3, successors=["m1"]),
        "m1": Lane(**{**scenes.lane("m1", scenes.straight((-250.0, 0.0), (0.0, 0.0)), speed_limit=33.3,
                                    successors=["m2"]).model_dump(), "predecessors": ["m0"]}),
        "m2": scenes.lane("m2", scenes.straight((0.0, 0.0), (250.0, 0.0)), speed_limit=33.3),
        "ramp": scenes.lane("ramp", scenes.straight((-150.0, -12.0), (0.0, 0.0)), speed_limit=22.2, successors=["m2"]),
    }
    line = scenes.stop_line("sl_ramp", lanes["ramp"], right_of_way=right_of_way)
    return scenes.Scene(lanes, [line], ["ramp", "m2"], scenes.ego_at([lanes["ramp"]], (ego_x, ego_x * 12 / 150), speed))


def decide(sc: scenes.Scene, **kw):
    params = DeciderParams.model_validate({**P.model_dump(), **kw})
    d, state = core.decide(sc.inputs(), DeciderState(), params, scenes.STAMP)
    return d.decision, state


def test_without_a_range_the_empty_road_is_clear():
    decision, _ = decide(merge())
    assert decision.kind == "clear"


def test_a_vehicle_unseen_beyond_a_short_range_keeps_ego_waiting_and_says_so():
    decision, state = decide(merge(), perception_range=100.0)
    assert decision.kind == "yield" and decision.yield_to == [] and not decision.held
    assert "edge of perception (100 m)" in decision.reason and "priority lane m1" in decision.reason
    # ego at x = -6: the range ends 106 m up the road, 2.9 s away at 1.1 x 33.3 m/s
    assert "could reach ego's path in 2.9 s at 36.6 m/s" in decision.reason and "after ego merges" in decision.reason
    assert state.last_kind == "yield" and state.last_collision == scenes.STAMP  # the hold runs from now


def test_one_lane_further_upstream_is_followed_and_far_enough_is_clear():
    # the range ends on m0, 300 m up the road: 8.2 s away, later than ego needs
    decision, _ = decide(merge(speed=20.0), perception_range=300.0)
    assert decision.kind in ("clear", "committed"), decision


def test_a_junction_itself_out_of_sight_is_left_alone():
    decision, _ = decide(merge(ego_x=-140.0, speed=20.0), perception_range=50.0)
    assert decision.kind == "clear"


def test_a_line_without_priority_lanes_has_no_edge():
    decision, _ = decide(merge(right_of_way=None), perception_range=100.0)
    assert decision.kind == "clear"


@pytest.mark.parametrize("bad", [0.0, -5.0, 5000.0])
def test_the_range_is_validated(bad):
    with pytest.raises(ValueError, match="perception_range"):
        DeciderParams.model_validate({**P.model_dump(), "perception_range": bad})
