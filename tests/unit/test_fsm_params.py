"""FSM parameters: validated with the field named; the decision's conversion for the core.

That fsm.yaml, the model and the README table agree: tests/unit/test_params_docs.py."""

import pytest

from giveway.runtime.params import ParamsError, load_params
from giveway.schemas.v1 import Clear, FailSafe, Leader, NoYieldArea, Yield, YieldDecision
from giveway.services.fsm.node import decision_from_message
from giveway.services.fsm.params import DEFAULT_PARAMS, FsmParams


def test_yaml_validates() -> None:
    params = load_params(FsmParams, DEFAULT_PARAMS)
    assert params.clear_hold == 0.5  # Autoware intersection module's stop->go hold


@pytest.mark.parametrize(
    "override,problem",
    [
        ("max_decel=0", "max_decel"),
        ("cruise_speed=-1", "cruise_speed"),
        ("brake_start_decel=4", "brake_start_decel"),
        ("max_emergency_decel=1", "max_emergency_decel"),
        ("unknown_knob=1", "unknown_knob"),
    ],
)
def test_invalid_parameters_are_rejected_with_the_field(override: str, problem: str) -> None:
    with pytest.raises(ParamsError, match=problem):
        load_params(FsmParams, DEFAULT_PARAMS, [override])


def test_decision_conversion_keeps_what_the_core_needs() -> None:
    base = {"stamp": 1.0, "source_stamp": 0.9, "source_seq": 4}
    y = decision_from_message(
        YieldDecision(
            **base,
            decision=Yield(
                stop_line="L",
                stop_line_kind="stop",
                distance_to_stop_line=12.0,
                yield_to=[3],
                reason="r",
            ),
            leader=Leader(track_id=2, gap=9.0, speed=3.0),
        )
    )
    assert (
        y.kind,
        y.stop_line,
        y.stop_line_kind,
        y.distance_to_stop_line,
        y.yield_to,
        y.reason,
    ) == ("yield", "L", "stop", 12.0, (3,), "r")
    assert y.leader is not None and (y.leader.gap, y.leader.speed, y.leader.track_id) == (
        9.0,
        3.0,
        2,
    )
    c = decision_from_message(
        YieldDecision(**base, decision=Clear(stop_line="L", distance_to_stop_line=-1.0))
    )
    assert (c.kind, c.distance_to_stop_line, c.leader) == ("clear", -1.0, None)
    f = decision_from_message(
        YieldDecision(
            **base, decision=FailSafe(reason="no map", stop_line="L", distance_to_stop_line=5.0)
        )
    )
    assert (f.kind, f.stop_line_kind, f.reason) == ("fail_safe", None, "no map")
    n = decision_from_message(YieldDecision(**base, decision=NoYieldArea(horizon=200.0)))
    assert (n.kind, n.stop_line) == ("no_yield_area", None)
