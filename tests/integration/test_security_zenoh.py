"""Mutual TLS and access control between two "computers" (two router processes).

The routers run `giveway router` with the configs of giveway.launcher.security:
TLS links only, a client certificate signed by the vehicle CA required,
publications allowed per certificate common name. Services are in-process
giveway Nodes whose Zenoh config file carries their own certificate.
"""

import json
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from conftest import wait_until

from giveway.launcher import security
from giveway.launcher.processes import free_port, wait_for_port
from giveway.runtime import Node, RuntimeConfig
from giveway.schemas import KeySpace, decode_envelope
from giveway.schemas.v1 import BehaviorState, StopLine, StopLines, YieldDecision
from giveway.schemas.v1.common import Pose
from giveway.schemas.v1.decision import FailSafe

pytestmark = pytest.mark.skipif(
    shutil.which("openssl") is None, reason="needs the openssl command for certificates"
)

ROUTERS = ["router-a", "router-b"]
KEYS = KeySpace("ego")


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> security.Pki:
    d = tmp_path_factory.mktemp("pki")
    vehicle = security.make_pki(d / "vehicle", [*ROUTERS, "yield_decider", "fsm", "map", "rogue"])
    # An intruder with its own CA, claiming the decider's name.
    intruder = security.make_pki(d / "intruder", ["yield_decider"])
    vehicle.identities["intruder"] = intruder["yield_decider"]
    return vehicle


@pytest.fixture
def net(pki: security.Pki, processes, tmp_path: Path) -> dict[str, str]:
    """Two routers over mutual TLS; returns their endpoints."""
    endpoints = {r: f"tls/127.0.0.1:{free_port()}" for r in ROUTERS}
    for i, r in enumerate(ROUTERS):
        cfg = security.write_config(
            security.router_config(pki, r, ROUTERS), tmp_path / f"{r}.json5"
        )
        argv = ["router", "--listen", endpoints[r], "--zenoh", str(cfg)]
        if i:
            argv += ["--connect", endpoints[ROUTERS[0]]]
        wait_for_port(endpoints[r], processes.giveway(*argv, name=r), timeout=15.0)
    return endpoints


@pytest.fixture
def nodes(pki: security.Pki, tmp_path: Path) -> Iterator:
    made: list[Node] = []

    def make(service: str, identity: str, endpoint: str) -> Node:
        cfg = security.write_config(
            security.client_config(pki, identity), tmp_path / f"client-{identity}.json5"
        )
        node = Node(service, RuntimeConfig(mode="client", connect=[endpoint], zenoh_file=cfg))
        made.append(node)
        return node

    yield make
    for node in made:
        node.close()


def _collect(node: Node, path: str) -> list[str]:
    """Raw samples of a stream, below Node's ordering checks: what reached the subscriber at all."""
    seen: list[str] = []
    lock = threading.Lock()
    stream_key = KEYS.stream(path)

    def on_sample(sample: zenoh.Sample) -> None:
        env = decode_envelope(sample.payload.to_bytes())
        message = env.message
        text = message.decision.reason if isinstance(message, YieldDecision) else message.reason
        with lock:
            seen.append(text)

    node._entities.append(node.session.declare_subscriber(stream_key, on_sample))
    return seen


def _decision(reason: str) -> YieldDecision:
    return YieldDecision(
        stamp=1.0, source_stamp=1.0, source_seq=1, decision=FailSafe(reason=reason)
    )


def _behavior(reason: str) -> BehaviorState:
    return BehaviorState(stamp=1.0, state="YieldStop", target_speed=0.0, since=1.0, reason=reason)


@pytest.mark.parametrize(
    ("path", "owner", "make"),
    [("decision/yield", "yield_decider", _decision), ("behavior/state", "fsm", _behavior)],
)
def test_only_the_owner_identity_publishes_a_guarded_stream(net, nodes, path, owner, make) -> None:
    listener = nodes("map", "map", net["router-b"])  # on the other computer
    seen = _collect(listener, path)
    legit = nodes(owner, owner, net["router-a"])
    # Same service name and a valid vehicle certificate, but not the owner's.
    rogue = nodes(owner, "rogue", net["router-a"])
    other_role = nodes(
        "fsm" if owner != "fsm" else "yield_decider",
        "fsm" if owner != "fsm" else "yield_decider",
        net["router-a"],
    )
    pubs = {
        "legit": legit.publisher(path),
        "rogue": rogue.publisher(path),
        "other_role": other_role.publisher(path),
    }

    def legit_arrived(n: int) -> bool:
        for who, pub in pubs.items():
            pub.put(make(who))
        return seen.count("legit") >= n

    assert wait_until(lambda: legit_arrived(1), timeout=10, interval=0.05), (
        f"the owner's {path} never arrived"
    )
    # Keep all three publishing well after the route is up: only the owner gets through.
    assert wait_until(lambda: legit_arrived(20), timeout=10, interval=0.05)
    assert set(seen) == {"legit"}, f"{path} reached the subscriber from: {sorted(set(seen))}"


def test_a_rogue_identity_cannot_claim_liveliness_or_stream(net, nodes) -> None:
    watcher = nodes("map", "map", net["router-b"])
    alive: dict[str, bool] = {}
    watcher.watch_liveliness(lambda name, up: alive.__setitem__(name, up))
    nodes("yield_decider", "yield_decider", net["router-a"])
    nodes("prediction", "rogue", net["router-a"])  # a fake prediction stage
    assert wait_until(lambda: alive.get("yield_decider") is True, timeout=10)
    # a legit token declared after the rogue one has come through: so would the rogue one
    nodes("fsm", "fsm", net["router-a"])
    assert wait_until(lambda: alive.get("fsm") is True, timeout=10)
    assert "prediction" not in alive


def test_latched_map_stream_still_reaches_a_late_joiner_through_acl(net, nodes) -> None:
    publisher = nodes("map", "map", net["router-a"])
    lines = StopLines(
        map_id="m",
        content_hash="0123456789",
        stop_lines=[
            StopLine(
                id="s1", lane="l1", pose=Pose(x=0.0, y=0.0, yaw=0.0), kind="yield", source="test"
            )
        ],
    )
    publisher.publisher("map/stop_lines").put(lines, stamp=1.0)
    late = nodes("fsm", "fsm", net["router-b"])
    got: list[StopLines] = []
    late.subscribe("map/stop_lines", lambda msg, env: got.append(msg))
    assert wait_until(lambda: bool(got), timeout=10), (
        "the latched stop lines never reached the late subscriber"
    )
    assert got[0].stop_lines[0].id == "s1"


@pytest.mark.parametrize("identity", [None, "intruder"], ids=["no-certificate", "foreign-ca"])
def test_a_client_without_a_vehicle_certificate_cannot_connect(
    net, pki, tmp_path, identity
) -> None:
    cfg = zenoh.Config.from_json5(json.dumps(security.client_config(pki, identity)))
    cfg.insert_json5("connect/endpoints", json.dumps([net["router-a"]]))
    cfg.insert_json5("connect/exit_on_failure", "true")
    cfg.insert_json5("connect/timeout_ms", "2000")
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        zenoh.open(cfg)
    # Same config with a vehicle certificate connects: the failure is the certificate.
    ok = zenoh.Config.from_json5(json.dumps(security.client_config(pki, "map")))
    ok.insert_json5("connect/endpoints", json.dumps([net["router-a"]]))
    ok.insert_json5("connect/exit_on_failure", "true")
    zenoh.open(ok).close()
