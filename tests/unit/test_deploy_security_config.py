"""The routers' access-control section: least privilege derived from the stream registry."""

from giveway.launcher.security import SERVICE_IDS, access_control
from giveway.schemas import KeySpace

DECISION = KeySpace("ego").stream("decision/yield").replace("/ego/", "/*/")
BEHAVIOR = KeySpace("ego").stream("behavior/state").replace("/ego/", "/*/")


def _grants(acl: dict, key: str, message: str = "put") -> set[str]:
    """Identities (CNs) with an allow rule for ``message`` on exactly ``key``."""
    rules = {r["id"]: r for r in acl["rules"]}
    subjects = {s["id"]: s for s in acl["subjects"]}
    who: set[str] = set()
    for policy in acl["policies"]:
        for rule_id in policy["rules"]:
            rule = rules[rule_id]
            if (
                rule["permission"] == "allow"
                and message in rule["messages"]
                and key in rule["key_exprs"]
            ):
                if "ingress" in rule["flows"]:
                    for sid in policy["subjects"]:
                        who |= set(subjects[sid]["cert_common_names"])
    return who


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
