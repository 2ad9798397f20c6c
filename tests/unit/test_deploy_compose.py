"""deploy/compose.yaml is generated from the placement: same services, commands, configs."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml
import zenoh

from giveway.launcher.compose import (
    BASE_ARG,
    IMAGE,
    SIM_IMAGE,
    ZENOH_IMAGE,
    compose_dict,
    compose_yaml,
    project_name,
)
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
    assert "name" not in doc, "compose v1 rejects a top-level name"
    for computer, comp in placement.computers.items():
        router = services[f"router-{computer}"]
        assert router["image"] == IMAGE, "routers are `giveway router` from the runtime image"
        assert router["build"]["target"] == "runtime"
        assert router["command"][:3] == ["router", "--zenoh", "/etc/giveway/zenoh/router.json5"]
        assert router["restart"] == "unless-stopped"
        assert router["networks"]["vehicle"]["ipv4_address"] == comp.address
        command = router["command"]
        assert command[command.index("--listen") + 1] == placement.router_endpoint(computer)
        connects = [command[i + 1] for i, a in enumerate(command) if a == "--connect"]
        assert connects == [placement.router_endpoint(o) for o in placement.peers_of(computer)]
        assert comp.address in router["healthcheck"]["test"][-1]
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


def test_zenohd_routers_are_an_option() -> None:
    placement = load_placement(DEPLOY / "placement" / COMPOSE_PLACEMENT)
    services = compose_dict(placement, zenohd=True)["services"]
    for computer in placement.computers:
        router = services[f"router-{computer}"]
        assert router["image"] == ZENOH_IMAGE and "build" not in router
        command = router["command"]
        assert command[:2] == ["-c", "/etc/zenoh/router.json5"]
        assert [command[i + 1] for i, a in enumerate(command) if a == "-e"] == [
            placement.router_endpoint(o) for o in placement.peers_of(computer)
        ]


def test_images_and_build_sections() -> None:
    """SUMO only where it runs: the scenario job and the bridge; one Dockerfile, BASE from the env."""
    doc = yaml.safe_load((DEPLOY / "compose.yaml").read_text())
    for name, svc in doc["services"].items():
        sim = name in ("scenario", "bridge")
        assert svc["image"] == (SIM_IMAGE if sim else IMAGE), name
        assert svc["build"] == {
            "context": "..",
            "dockerfile": "deploy/Dockerfile",
            "target": "sim" if sim else "runtime",
            "args": {"BASE": BASE_ARG},
        }, name
    assert BASE_ARG == "${GIVEWAY_BASE_IMAGE:-python:3.11-slim}"


def test_project_name_comes_from_the_env_file() -> None:
    placement = load_placement(DEPLOY / "placement" / COMPOSE_PLACEMENT)
    env = dict(
        line.split("=", 1) for line in (DEPLOY / ".env").read_text().splitlines() if "=" in line
    )
    assert env["COMPOSE_PROJECT_NAME"] == project_name(placement) == "giveway-ego"
    assert f"-p {project_name(placement)}" in (DEPLOY / "compose.yaml").read_text()


def _installed_composes() -> list[tuple[str, list[str] | None]]:
    """(name, argv or None when that compose is not installed), for both generations."""
    v2 = None
    if shutil.which("docker"):
        probe = subprocess.run(["docker", "compose", "version"], capture_output=True, timeout=30)
        v2 = ["docker", "compose"] if probe.returncode == 0 else None
    v1 = [shutil.which("docker-compose")] if shutil.which("docker-compose") else None
    return [("v1 docker-compose", v1), ("v2 docker compose", v2)]


@pytest.mark.parametrize(("name", "argv"), _installed_composes(), ids=lambda x: str(x).split()[0])
def test_installed_compose_accepts_the_file(name: str, argv: list[str] | None) -> None:
    """The installed compose's own `config`: the file as that generation reads it."""
    if argv is None:
        pytest.skip(f"{name} is not installed")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COMPOSE_", "GIVEWAY_BASE"))}
    done = subprocess.run(
        [*argv, "-f", str(DEPLOY / "compose.yaml"), "config"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        cwd=DEPLOY.parent,
    )
    assert done.returncode == 0, f"{name} rejects deploy/compose.yaml:\n{done.stderr}"
    read = yaml.safe_load(done.stdout)
    committed = yaml.safe_load((DEPLOY / "compose.yaml").read_text())
    assert set(read["services"]) == set(committed["services"])
    for svc in read["services"].values():
        assert svc["build"]["args"]["BASE"] == "python:3.11-slim"
        assert Path(svc["build"]["context"]).resolve() == DEPLOY.parent
    if "name" in read:  # v2 prints the project name it took from deploy/.env
        assert read["name"] == "giveway-ego"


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


def test_dockerfile_has_a_runtime_and_a_sim_target() -> None:
    text = (DEPLOY / "Dockerfile").read_text()
    stages = [line.split()[-1] for line in text.splitlines() if line.startswith("FROM ")]
    assert {"runtime", "sim"} <= set(stages)
    assert stages[-1] == "sim", "the default target carries everything"
    assert stages.index("runtime") < stages.index("sim-base"), (
        "the classic builder runs every stage above its target: SUMO's stages come after runtime"
    )
    assert "ARG BASE=python:3.11-slim" in text and "FROM ${BASE} AS base" in text
    assert text.count('ENTRYPOINT ["giveway"]') == 2 and text.count("USER giveway") == 2
    assert "MPLCONFIGDIR=/tmp/matplotlib" in text
    sim_packages = next(
        line for line in text.splitlines() if line.startswith("ARG SIM_PACKAGES=")
    ).split('"')[1].split()
    assert "libatomic1" in sim_packages
    assert "COPY deploy/wheels/" in text, "the wheelhouse is installed from when present"
    assert "COPY deploy ./" not in text, "the wheelhouse must not reach an image"


def test_build_context_is_the_root_dockerignore() -> None:
    """The classic builder and compose v1 read only <context>/.dockerignore."""
    assert not (DEPLOY / "Dockerfile.dockerignore").exists()
    lines = (DEPLOY.parent / ".dockerignore").read_text().splitlines()
    ignored = [line.strip() for line in lines if line.strip() and not line.startswith("#")]
    assert {".git", ".venv", "tests"} <= set(ignored)
    assert not any(p.startswith("deploy") for p in ignored), "deploy/wheels/ is build input"


def test_sim_extra_holds_sumo_and_the_runtime_imports_none_of_it() -> None:
    """The runtime image installs the dependencies without the sim extra: nothing the
    services, the router or the health check import may need SUMO's packages."""
    import tomllib

    project = tomllib.loads((DEPLOY.parent / "pyproject.toml").read_text())["project"]
    sumo = {"eclipse-sumo", "libsumo", "traci"}
    names = {r.split(">")[0].split("=")[0].split("[")[0] for r in project["dependencies"]}
    assert not names & sumo
    assert {r.split(">")[0] for r in project["optional-dependencies"]["sim"]} == sumo
    assert "giveway[sim]" in project["optional-dependencies"]["dev"]
    root = DEPLOY.parent
    runtime_code = [*root.glob("services/**/*.py"), *root.glob("giveway/runtime/**/*.py")]
    runtime_code += [root / "giveway/launcher/health.py", root / "giveway/cli.py"]
    for path in runtime_code:
        for line in path.read_text().splitlines():
            words = line.split()
            if words[:1] in (["import"], ["from"]) and len(words) > 1:
                module = words[1].split(".")[0]
                assert module not in {"libsumo", "traci", "sumo"}, f"{path}: {line.strip()}"
                assert not line.strip().startswith("from giveway.sim"), f"{path}: {line.strip()}"
