"""The routers' access-control section: least privilege derived from the stream registry,
and certificates that are good for one role only."""

import shutil
from pathlib import Path

import pytest
import zenoh

from giveway.launcher.security import OBSERVERS, READS, SERVICE_IDS, access_control, make_pki
from giveway.runtime.tls import describe
from giveway.schemas import STREAM_VERSIONS, KeySpace

DECISION = KeySpace("ego").stream("decision/yield").replace("/ego/", "/*/")
BEHAVIOR = KeySpace("ego").stream("behavior/state").replace("/ego/", "/*/")
ROUTERS = ["router-a", "router-b"]


def _grants(acl: dict, key: str, message: str = "put", flow: str = "ingress", *, routers: bool = False) -> set[str]:
    """Identities (CNs) with an allow rule for ``message`` in ``flow`` on a key expression that
    includes ``key`` (Zenoh's rule: the rule's key must include the message's)."""
    rules = {r["id"]: r for r in acl["rules"]}
    subjects = {s["id"]: s for s in acl["subjects"]}
    who: set[str] = set()
    for policy in acl["policies"]:
        for rule_id in policy["rules"]:
            rule = rules[rule_id]
            if (
                rule["permission"] == "allow"
                and message in rule["messages"]
                and flow in rule["flows"]
                and any(zenoh.KeyExpr(k).includes(zenoh.KeyExpr(key)) for k in rule["key_exprs"])
            ):
                for sid in policy["subjects"]:
                    who |= set(subjects[sid]["cert_common_names"])
    return who if routers else who - set(ROUTERS)


def _readers(acl: dict, key: str) -> set[str]:
    """Who may subscribe to ``key`` and be handed its samples (routers relaying aside)."""
    subscribe = _grants(acl, key, "declare_subscriber", "ingress")
    assert subscribe == _grants(acl, key, "put", "egress"), key
    return subscribe


def test_only_the_decider_and_the_fsm_may_publish_their_streams() -> None:
    acl = access_control(["router-a", "router-b"])
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert _grants(acl, DECISION) == {"yield_decider"}
    assert _grants(acl, BEHAVIOR) == {"fsm"}


def test_every_service_produces_at_least_its_diagnostics_and_liveliness() -> None:
    acl = access_control(["router-a"])
    for service in SERVICE_IDS:
        assert service in _grants(acl, f"giveway/*/diagnostics/{service}/@v1")
        assert service in _grants(acl, f"giveway/*/alive/{service}", "liveliness_token")


def test_only_routers_relay_everything() -> None:
    acl = access_control(["router-a", "router-b"])
    relay = next(r for r in acl["rules"] if r["id"] == "transit")
    policy = next(p for p in acl["policies"] if "transit" in p["rules"])
    subjects = {s["id"]: s for s in acl["subjects"]}
    assert {cn for sid in policy["subjects"] for cn in subjects[sid]["cert_common_names"]} == {
        "router-a",
        "router-b",
    }
    assert "put" in relay["messages"]


def test_reading_is_per_identity_and_denied_by_default() -> None:
    acl = access_control(ROUTERS, "ego")
    keys = KeySpace("ego")
    assert _readers(acl, keys.stream("decision/yield")) == {"fsm", "sim_bridge"}
    assert _readers(acl, keys.stream("behavior/state")) == {"sim_bridge"}
    assert _readers(acl, keys.stream("ego/state")) == {"yield_decider", "fsm"}
    assert _readers(acl, keys.stream("perception/objects")) == {"prediction"}
    assert _readers(acl, keys.stream("prediction/objects")) == {"yield_decider"}
    assert _readers(acl, keys.stream("prediction/objects", 1)) == {"yield_decider"}
    assert _readers(acl, keys.stream("map/lanes")) == {"prediction", "yield_decider"}
    assert _readers(acl, keys.all_diagnostics()) == {"sim_bridge", "up_health"}
    # nobody outside the vehicle's identities, and no rule open to every identity
    assert all(len(s["cert_common_names"]) == 1 for s in acl["subjects"] if s["id"] != "routers")


@pytest.mark.parametrize("identity", [*SERVICE_IDS, *OBSERVERS])
def test_each_identity_reads_exactly_its_streams(identity: str) -> None:
    acl = access_control(ROUTERS, "ego")
    keys = KeySpace("ego")
    for path, versions in STREAM_VERSIONS.items():
        for major in versions:
            key = keys.all_diagnostics() if path == "diagnostics" else keys.stream(path, major)
            assert (identity in _readers(acl, key)) is (path in READS[identity]), (identity, key)


def test_the_health_watcher_reads_only_liveliness_and_diagnostics() -> None:
    acl = access_control(ROUTERS, "ego")
    keys = KeySpace("ego")
    watcher = "up_health"
    assert watcher in _grants(acl, keys.all_liveliness(), "declare_liveliness_subscriber")
    assert watcher in _grants(acl, keys.liveliness("fsm"), "liveliness_token", "egress")
    assert READS[watcher] == ("diagnostics",)
    assert watcher not in _grants(acl, keys.all_streams(1), "declare_subscriber")
    assert watcher not in _grants(acl, keys.query("map/route"), "query")
    # and it publishes nothing but its own Diagnostics and token
    assert _grants(acl, keys.diagnostics(watcher)) == {watcher}
    assert watcher not in _grants(acl, keys.stream("decision/yield"))


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command")
def test_certificates_are_good_for_one_role_only(tmp_path: Path) -> None:
    pki = make_pki(tmp_path, ["fsm"], {"router-a": ["10.77.0.2"]})
    assert describe(pki["fsm"].cert) == "CN=fsm, issued by CN=giveway-ca, for clients"
    router = pki.routers["router-a"]
    assert describe(router.server.cert) == "CN=router-a, issued by CN=giveway-ca, for servers"
    assert describe(router.link.cert) == "CN=router-a, issued by CN=giveway-ca, for clients"
    assert router.server.name == router.link.name == "router-a"
