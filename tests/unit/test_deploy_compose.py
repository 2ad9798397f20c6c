"""deploy/compose.yaml is generated from the placement: same services, commands, configs."""

import json
from pathlib import Path

import pytest
import yaml
import zenoh

from giveway.launcher.compose import ZENOH_IMAGE, compose_dict, compose_yaml
from giveway.launcher.placement import SERVICES, load_placement, service_argv

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
COMPOSE_PLACEMENT = "three-computers.yaml"


def test_committed_compose_file_equals_the_generated_one() -> None:
    placement = load_placement(DEPLOY / "placement" / COMPOSE_PLACEMENT)
    assert (DEPLOY / "compose.yaml").read_text() == compose_yaml(placement, COMPOSE_PLACEMENT), (
        "deploy/compose.yaml drifted from the placement: regenerate it with "
        f"`giveway up --placement deploy/placement/{COMPOSE_PLACEMENT} --print-compose"
        " > deploy/compose.yaml`"
    )


def test_zenoh_image_matches_the_python_package() -> None:
    from importlib.metadata import version

    assert ZENOH_IMAGE == f"eclipse/zenoh:{version('eclipse-zenoh')}"


@pytest.mark.parametrize("name", ["single.yaml", "three-computers.yaml"])
def test_compose_runs_the_placement(name: str) -> None:
    placement = load_placement(DEPLOY / "placement" / name)
    doc = compose_dict(placement)
    services = doc["services"]
    for computer, comp in placement.computers.items():
        router = services[f"router-{computer}"]
        assert router["image"] == ZENOH_IMAGE
        assert router["restart"] == "unless-stopped"
        assert router["networks"]["vehicle"]["ipv4_address"] == comp.address
        connects = [router["command"][i + 1] for i, a in enumerate(router["command"]) if a == "-e"]
        assert connects == [placement.router_endpoint(o) for o in placement.peers_of(computer)]
        for service in comp.services:
            entry = services[service]
            spec = SERVICES[service]
            env = entry["environment"]
            assert env["GIVEWAY_ZENOH_CONNECT"] == placement.router_endpoint(computer)
            assert env["GIVEWAY_ZENOH_MODE"] == "client"
            assert env["GIVEWAY_ZENOH_CONFIG"].endswith("/" + spec.config)
            assert f"router-{computer}" in entry["depends_on"]
            if spec.episodic:
                assert entry["restart"] == "no"
                healthy = {
                    n for n, d in entry["depends_on"].items() if d["condition"] == "service_healthy"
                }
                assert healthy == {s for s in SERVICES if not SERVICES[s].episodic}
            else:
                assert entry["restart"] == "unless-stopped"
                check = entry["healthcheck"]["test"]
                assert check[:4] == ["CMD", "python", "-m", "giveway.launcher.health"]
                assert check[-1] == spec.liveliness
    addresses = [
        n["vehicle"]["ipv4_address"] for s in services.values() if (n := s.get("networks"))
    ]
    assert len(addresses) == len(set(addresses)), "two containers share an address"
    assert doc["networks"]["vehicle"]["ipam"]["config"][0]["subnet"] == placement.subnet


def test_compose_commands_are_the_launcher_commands() -> None:
    placement = load_placement(DEPLOY / "placement" / COMPOSE_PLACEMENT)
    services = compose_dict(placement)["services"]
    from giveway.launcher.compose import container_values

    for service in SERVICES:
        assert services[service]["command"] == service_argv(service, container_values())


def test_per_computer_compose_uses_host_networking() -> None:
    placement = load_placement(DEPLOY / "placement" / "three-computers.yaml")
    doc = compose_dict(placement, "planning")
    assert set(doc["services"]) == {"router-planning", "decider"}
    assert all(s["network_mode"] == "host" for s in doc["services"].values())
    assert "networks" not in doc
    with pytest.raises(KeyError, match="no computer"):
        compose_dict(placement, "trunk")


def test_mounted_files_exist_and_zenoh_configs_parse() -> None:
    doc = yaml.safe_load((DEPLOY / "compose.yaml").read_text())
    for svc in doc["services"].values():
        for volume in svc.get("volumes", []):
            src = volume.split(":")[0]
            if src.startswith("."):
                assert (DEPLOY / src).exists(), f"{src} is mounted but missing"
    for name in ("router", "peer", "client"):
        cfg = zenoh.Config.from_file(str(DEPLOY / "zenoh" / f"{name}.json5"))
        assert json.loads(cfg.get_json("mode")) == name
        assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
        assert json.loads(cfg.get_json("connect/endpoints")) in ([], {}), (
            "endpoints come from the environment"
        )


def test_dockerfile_is_one_image_with_giveway_entrypoint() -> None:
    text = (DEPLOY / "Dockerfile").read_text()
    assert 'ENTRYPOINT ["giveway"]' in text
    assert text.count("FROM ") == 1
