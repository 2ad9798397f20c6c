"""Node over real Zenoh: ``sources=`` (or the runtime's ``check_sources``) takes a stream only
from its producers; every other claimed source is rejected with the reason and never handled."""

import pytest
from conftest import wait_until

from giveway.runtime import Node, RuntimeConfig
from giveway.schemas.v1 import FailSafe, YieldDecision


def _decision(reason: str) -> YieldDecision:
    return YieldDecision(stamp=1.0, source_stamp=1.0, source_seq=1, decision=FailSafe(reason=reason))


@pytest.mark.parametrize("how", ["sources", "check_sources"])
def test_a_stream_is_taken_only_from_its_producer(router, how):
    handled: list[str] = []
    rx_runtime = RuntimeConfig(connect=[router], check_sources=how == "check_sources")
    with Node("fsm", rx_runtime) as rx, Node("yield_decider", RuntimeConfig(connect=[router])) as real, \
            Node("bench", RuntimeConfig(connect=[router])) as other:
        kwargs = {"sources": ["yield_decider"]} if how == "sources" else {}
        rx.subscribe("decision/yield", lambda m, _e: handled.append(m.decision.reason), **kwargs)
        real_pub, other_pub = real.publisher("decision/yield"), other.publisher("decision/yield")

        def both_arrived() -> bool:
            other_pub.put(_decision("other"))
            real_pub.put(_decision("real"))
            return "real" in handled and rx.diagnostics.snapshot(0.0).counters.get("rejected/decision/yield", 0) > 0

        assert wait_until(both_arrived, timeout=15, interval=0.05)
        reasons = {r.reason for r in rx.diagnostics.snapshot(0.0).rejections}
    assert set(handled) == {"real"}
    assert reasons == {"source 'bench' is not a producer of decision/yield (taken from: yield_decider)"}


def test_without_a_check_any_source_is_taken(router):
    handled: list[str] = []
    with Node("fsm", RuntimeConfig(connect=[router])) as rx, Node("bench", RuntimeConfig(connect=[router])) as other:
        rx.subscribe("decision/yield", lambda m, _e: handled.append(m.decision.reason))
        pub = other.publisher("decision/yield")
        assert wait_until(lambda: pub.put(_decision("other")) is not None and bool(handled), timeout=15)
