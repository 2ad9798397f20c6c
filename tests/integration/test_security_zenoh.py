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
from giveway.runtime import Node, RuntimeConfig, tls
from giveway.schemas import KeySpace, decode_envelope, encode
from giveway.schemas.v1 import (
    BehaviorState,
    Clear,
    Dimensions,
    EgoState,
    StopLine,
    StopLines,
    Yield,
    YieldDecision,
)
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
    vehicle = security.make_pki(
        d / "vehicle",
        ["yield_decider", "fsm", "map", "prediction", "sim_bridge", "up_health", "rogue"],
        {r: ["127.0.0.1"] for r in ROUTERS},
    )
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
    listener = nodes("sim_bridge", "sim_bridge", net["router-b"])  # reads both; on the other computer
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
    watcher = nodes("up_health", "up_health", net["router-b"])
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
    late = nodes("prediction", "prediction", net["router-b"])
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


def _refused(cfg_json: dict, endpoint: str) -> None:
    cfg = zenoh.Config.from_json5(json.dumps(cfg_json))
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    cfg.insert_json5("connect/exit_on_failure", "true")
    cfg.insert_json5("connect/timeout_ms", "2000")
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        zenoh.open(cfg)


def _files(config: dict, tmp_path: Path, name: str) -> tls.TlsFiles:
    files = tls.tls_files(security.write_config(config, tmp_path / f"{name}.json5"))
    assert files is not None
    return files


def test_a_service_certificate_is_refused_as_a_router(pki, processes, tmp_path) -> None:
    # a fake router listening with the prediction's (client) certificate
    fake = security.router_config(pki, "router-a", ROUTERS)
    fake["transport"]["link"]["tls"] = security.tls_section(
        pki.ca, pki.routers["router-a"].link, listen=pki["prediction"]
    )
    endpoint = f"tls/127.0.0.1:{free_port()}"
    cfg = security.write_config(fake, tmp_path / "fake.json5")
    wait_for_port(endpoint, processes.giveway("router", "--listen", endpoint, "--zenoh", str(cfg)), timeout=15)
    client = security.client_config(pki, "fsm")
    _refused(client, endpoint)
    why = tls.explain(endpoint, _files(client, tmp_path, "fsm"))
    assert why is not None and why.startswith(f"this side refused the router's certificate at {endpoint}"), why
    assert "CN=prediction" in why and "for clients" in why and str(pki.ca) in why


def test_a_router_certificate_is_refused_as_a_client(net, pki, tmp_path) -> None:
    client = security.client_config(pki, "fsm")
    client["transport"]["link"]["tls"] = security.tls_section(pki.ca, pki.routers["router-b"].server)
    _refused(client, net["router-a"])
    why = tls.explain(net["router-a"], _files(client, tmp_path, "as-client"))
    assert why is not None and why.startswith(f"the router at {net['router-a']} refused this side's certificate"), why
    assert "CN=router-b" in why and "for servers" in why


@pytest.mark.parametrize(
    ("identity", "said"),
    [(None, "the router requires a client certificate"), ("intruder", "not signed by a CA the router trusts")],
    ids=["no-certificate", "foreign-ca"],
)
def test_a_refused_handshake_is_one_line_naming_the_certificate_and_the_ca(
    net, pki, processes, tmp_path, identity, said
) -> None:
    cfg = security.write_config(security.client_config(pki, identity), tmp_path / "client.json5")
    proc = processes.giveway(
        "fsm", "serve", "--mode", "client", "--connect", net["router-a"], "--zenoh", str(cfg), name="fsm"
    )
    assert wait_until(lambda: "tls_refused" in processes.log_of(proc), timeout=30), processes.log_of(proc)
    lines = [line for line in processes.log_of(proc).splitlines() if "tls_refused" in line]
    assert len(lines) == 1, lines
    assert said in lines[0] and str(pki.ca) in lines[0] and net["router-a"] in lines[0]
    if identity is not None:
        assert str(pki["intruder"].cert) in lines[0] and "CN=yield_decider" in lines[0]


def test_the_health_watcher_reads_only_liveliness_and_diagnostics(net, nodes) -> None:
    watcher = nodes("up_health", "up_health", net["router-b"])
    bridge = nodes("sim_bridge", "sim_bridge", net["router-b"])  # reads decisions: they do flow
    decisions_at_watcher, decisions_at_bridge = _collect(watcher, "decision/yield"), _collect(bridge, "decision/yield")
    alive: dict[str, bool] = {}
    diagnostics: list[str] = []
    watcher.watch_liveliness(lambda name, up: alive.__setitem__(name, up))
    watcher.subscribe_diagnostics(lambda msg, _env: diagnostics.append(msg.service))
    decider = nodes("yield_decider", "yield_decider", net["router-a"])
    pub = decider.publisher("decision/yield")

    def flowing() -> bool:
        pub.put(_decision("to the bridge"))
        return len(decisions_at_bridge) >= 20 and "yield_decider" in diagnostics

    assert wait_until(lambda: alive.get("yield_decider") is True, timeout=10)
    assert wait_until(flowing, timeout=15, interval=0.05)
    assert decisions_at_watcher == []


def test_a_forged_decision_from_another_identity_changes_nothing_the_fsm_does(
    net, pki, nodes, processes, tmp_path
) -> None:
    cfg = security.write_config(security.client_config(pki, "fsm"), tmp_path / "fsm.json5")
    fsm = processes.giveway(
        "fsm", "serve", "--mode", "client", "--connect", net["router-b"], "--zenoh", str(cfg), name="fsm"
    )
    bridge = nodes("sim_bridge", "sim_bridge", net["router-b"])
    states: list[BehaviorState] = []
    fsm_diagnostics: list = []
    bridge.subscribe("behavior/state", lambda msg, _env: states.append(msg))
    bridge.subscribe_diagnostics(lambda msg, _env: fsm_diagnostics.append(msg) if msg.service == "fsm" else None)
    decider = nodes("yield_decider", "yield_decider", net["router-a"])
    # a vehicle identity that is not the decider, claiming to be it, its session and a huge seq
    forger = nodes("yield_decider", "prediction", net["router-a"])
    decisions, ego = decider.publisher("decision/yield"), bridge.publisher("ego/state")
    key = KEYS.stream("decision/yield")
    sent: list[int] = []
    stamps = iter(range(1, 100_000))

    def step(forge: bool) -> None:
        t = float(next(stamps)) * 0.1
        ego.put(EgoState(stamp=t, pose=Pose(x=0.0, y=0.0, yaw=0.0), speed=5.0,
                         dimensions=Dimensions(length=4.5, width=1.8)))
        tag = len(sent) + 1
        sent.append(tag)
        decisions.put(YieldDecision(stamp=t, source_stamp=t, source_seq=tag, decision=Yield(
            stop_line="s1", distance_to_stop_line=30.0, yield_to=[7], reason="a car comes")))
        if forge:
            clear = YieldDecision(stamp=t + 0.05, source_stamp=t + 0.05, source_seq=10**9 + tag,
                                  decision=Clear(stop_line="s1", distance_to_stop_line=30.0))
            forger.session.put(key, encode(clear, seq=2**62 + tag, source="yield_decider",
                                           session=decider.session_id))

    def answered(n: int, forge: bool) -> bool:
        step(forge)
        return len({s.source_seq for s in states if s.source_seq is not None}) >= n

    assert wait_until(lambda: answered(5, False), timeout=30, interval=0.1), processes.log_of(fsm)[-2000:]
    before = len(sent)
    assert wait_until(lambda: answered(before + 20, True), timeout=30, interval=0.1)
    forged_at = len(states)
    stepped = {s.source_seq for s in states if s.source_seq is not None}
    assert stepped <= set(sent), f"the FSM stepped forged decisions: {sorted(stepped - set(sent))[:5]}"
    assert {s.state for s in states[forged_at - 20:]} == {"YieldStop"}, {s.state for s in states}
    # the FSM received nothing but the decisions it stepped: the forged ones never reached it
    def received_only_what_it_stepped() -> bool:
        stepped = {s.source_seq for s in states if s.source_seq is not None}
        got = fsm_diagnostics[-1].counters.get("received/decision/yield", 0) if fsm_diagnostics else -1
        return stepped <= set(sent) and got == len(stepped)

    assert wait_until(received_only_what_it_stepped, timeout=10), (fsm_diagnostics[-1:], len(sent))
    assert fsm_diagnostics[-1].counters.get("rejected/decision/yield", 0) == 0
