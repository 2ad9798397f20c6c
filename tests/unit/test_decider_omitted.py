"""The decision lists the vehicles of interest and counts the agents a filter removed
(``list_filtered_agents`` false, the default); both settings decide the same."""

from giveway.runtime.params import load_params
from giveway.schemas import decode, encode
from giveway.schemas.v1 import YieldDecision
from giveway.services.yield_decider import core
from giveway.services.yield_decider.inputs import DeciderState
from giveway.services.yield_decider.params import DEFAULT_PARAMS, DeciderParams
from giveway.testing import decider_scenes as scenes

COUNTED = load_params(DeciderParams, DEFAULT_PARAMS)
LISTED = load_params(DeciderParams, DEFAULT_PARAMS, ["list_filtered_agents=true"])


def _decide(inputs, params):
    return core.decide(inputs, DeciderState(), params, scenes.STAMP)[0]


def test_by_default_figure4_lists_the_collider_and_counts_the_two_filtered_agents():
    assert COUNTED.list_filtered_agents is False
    d = _decide(scenes.figure4().inputs(), COUNTED)
    assert [(a.track_id, a.verdict) for a in d.decision.agents] == [(3, "collision")]
    assert d.decision.omitted == {"enters_before_stop_line": 1, "route_follower": 1}
    # the count survives the wire
    assert decode(encode(d, seq=1, source="test"), YieldDecision).decision.omitted == d.decision.omitted


def test_listing_every_agent_leaves_nothing_omitted():
    d = _decide(scenes.figure4().inputs(), LISTED)
    assert {a.track_id: a.verdict for a in d.decision.agents} == {
        1: "enters_before_stop_line", 2: "route_follower", 3: "collision"
    }
    assert d.decision.omitted == {}


def test_both_settings_decide_the_same_on_crowded_scenes():
    for seed in range(4):
        inputs = scenes.crowded(100, seed=seed).inputs()
        counted, listed = _decide(inputs, COUNTED), _decide(inputs, LISTED)
        vois = [a for a in listed.decision.agents if a.verdict in ("no_conflict", "collision")]
        assert counted.decision.agents == vois
        by_verdict: dict[str, int] = {}
        for a in listed.decision.agents:
            if a not in vois:
                by_verdict[a.verdict] = by_verdict.get(a.verdict, 0) + 1
        assert counted.decision.omitted == by_verdict
        assert sum(counted.decision.omitted.values()) + len(vois) == 100
        strip = {"agents", "omitted"}
        assert counted.decision.model_dump(exclude=strip) == listed.decision.model_dump(exclude=strip)
        assert counted.leader == listed.leader
