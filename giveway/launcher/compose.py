"""The compose file of a placement: generated, never written by hand.

``deploy/compose.yaml`` is ``compose_yaml(three-computers placement)``; a test
regenerates it and fails on any difference, so the containers run exactly the
services, commands and Zenoh configs that ``giveway up`` runs.

Without ``computer`` the whole vehicle runs on one Docker host: every router gets
its placement address on a compose network with the placement's subnet, so the
router mesh and every service's endpoint are the ones of the real vehicle. With
``computer`` the file is for that one computer (host networking: the address is
the computer's own).

The file is one both compose generations read: no top-level ``name`` (compose v1
rejects it; the project name comes from ``deploy/.env`` or ``-p``). Routers are
``giveway router`` from the project's runtime image, so nothing is pulled from a
registry; ``zenohd=True`` uses the ``eclipse/zenoh`` image instead, whose flags differ.
The scenario job and the bridge run SUMO and use the ``sim`` image; the others the
``runtime`` image (deploy/Dockerfile's two targets).
"""

import ipaddress
from typing import Any

import yaml

from giveway.launcher.placement import SERVICES, Placement, service_argv

ZENOH_IMAGE = "eclipse/zenoh:1.10.2"  # same release as the eclipse-zenoh Python package
IMAGE = "giveway:0.1.0"  # the Dockerfile's runtime target: services and routers, no SUMO
SIM_IMAGE = "giveway-sim:0.1.0"  # its sim target: with SUMO, for the scenario job and the bridge
BASE_ARG = "${GIVEWAY_BASE_IMAGE:-python:3.11-slim}"  # deploy/offline-image.sh makes a local one
ROUTER_CONFIG = "router.json5"
# Health checks: a container is healthy at its first passing check; failures count only
# after start_period. On a loaded 2-core machine a Python service took over 50 s to start
# and a check (interpreter, Zenoh session, liveliness query) over 4 s to answer.
HEALTH_TIMING = {"interval": "5s", "timeout": "15s", "retries": 3, "start_period": "180s"}
SCENARIO_DIR = "/var/lib/giveway/scenario"
ZENOH_DIR = "/etc/giveway/zenoh"
SCENARIO_JOB = "scenario"  # one-shot: builds the network the map serves and the bridge drives
DEFAULT_SCENARIO = {"scenario": "roundabout", "seed": "1", "episode": "0", "clock": "lockstep"}


def container_values(scenario: dict[str, str] | None = None) -> dict[str, str]:
    values = {**DEFAULT_SCENARIO, **(scenario or {})}
    return {
        **values,
        "map_file": f"{SCENARIO_DIR}/map.net.xml",
        "json": f"{SCENARIO_DIR}/verdict.json",
    }


def project_name(placement: Placement, computer: str | None = None) -> str:
    """The compose project: ``COMPOSE_PROJECT_NAME`` in deploy/.env, or ``-p``."""
    return f"giveway-{placement.vehicle}" + (f"-{computer}" if computer else "")


def build_section(target: str) -> dict[str, Any]:
    """The build section of an image: one Dockerfile, its base image from the environment."""
    return {
        "context": "..",
        "dockerfile": "deploy/Dockerfile",
        "target": target,
        "args": {"BASE": BASE_ARG},
    }


def compose_dict(
    placement: Placement, computer: str | None = None, *, zenohd: bool = False
) -> dict[str, Any]:
    names = [computer] if computer else list(placement.computers)
    if computer is not None and computer not in placement.computers:
        raise KeyError(
            f"no computer {computer!r} in the placement; known: {sorted(placement.computers)}"
        )
    values = container_values()
    host_net = computer is not None
    services: dict[str, Any] = {}
    for name in names:
        comp = placement.computers[name]
        services[f"router-{name}"] = _router_entry(placement, name, host_net=host_net, zenohd=zenohd)
        if any(s in ("map", "bridge") for s in comp.services) and SCENARIO_JOB not in services:
            services[SCENARIO_JOB] = _scenario_job(values)
        for service in comp.services:
            services[service] = _service_entry(
                placement, name, service, names=names, values=values, host_net=host_net
            )
    doc: dict[str, Any] = {
        "services": services,
        "volumes": {"scenario": {}},
    }
    if not host_net:
        doc["networks"] = {
            "vehicle": {"driver": "bridge", "ipam": {"config": [{"subnet": placement.subnet}]}}
        }
    return doc


def _networking(address: str, *, host_net: bool) -> dict[str, Any]:
    if host_net:
        return {"network_mode": "host"}
    return {"networks": {"vehicle": {"ipv4_address": address}}}


def _router_entry(
    placement: Placement, name: str, *, host_net: bool, zenohd: bool = False
) -> dict[str, Any]:
    """The Zenoh router container of computer ``name``, linked to its peers' routers."""
    comp = placement.computers[name]
    listen = f"tcp/{'0.0.0.0' if host_net else comp.address}:{placement.zenoh_port}"
    peers = [placement.router_endpoint(other) for other in placement.peers_of(name)]
    if zenohd:
        command = ["-c", f"/etc/zenoh/{ROUTER_CONFIG}", "-l", listen]
        for endpoint in peers:
            command += ["-e", endpoint]
        return {
            "image": ZENOH_IMAGE,
            "command": command,
            "environment": {"RUST_LOG": "info"},
            "volumes": [f"./zenoh/{ROUTER_CONFIG}:/etc/zenoh/{ROUTER_CONFIG}:ro"],
            "restart": "unless-stopped",
            **_networking(comp.address, host_net=host_net),
        }
    command = ["router", "--zenoh", f"{ZENOH_DIR}/{ROUTER_CONFIG}", "--listen", listen]
    for endpoint in peers:
        command += ["--connect", endpoint]
    # Healthy once it accepts connections on its own endpoint.
    probe = ("127.0.0.1" if host_net else comp.address, placement.zenoh_port)
    return {
        "image": IMAGE,
        "build": build_section("runtime"),
        "command": command,
        "volumes": [f"./zenoh:{ZENOH_DIR}:ro"],
        "restart": "unless-stopped",
        **_networking(comp.address, host_net=host_net),
        "healthcheck": {
            "test": [
                "CMD",
                "python",
                "-c",
                f"import socket; socket.create_connection({probe!r}, 2).close()",
            ],
            **HEALTH_TIMING,
        },
    }


def _scenario_job(values: dict[str, str]) -> dict[str, Any]:
    """The one-shot container that builds the scenario's network into the shared volume."""
    return {
        "image": SIM_IMAGE,
        "build": build_section("sim"),
        "command": [
            "up",
            "--prepare-scenario",
            SCENARIO_DIR,
            "--scenario",
            values["scenario"],
            "--seed",
            values["seed"],
        ],
        "volumes": ["scenario:/var/lib/giveway"],
        "restart": "no",
        "network_mode": "none",
    }


def _service_entry(
    placement: Placement,
    name: str,
    service: str,
    *,
    names: list[str],
    values: dict[str, str],
    host_net: bool,
) -> dict[str, Any]:
    """The container of ``service`` on computer ``name`` (``names``: the computers in this file)."""
    spec = SERVICES[service]
    router = f"router-{name}"
    depends: dict[str, Any] = {router: {"condition": "service_started"}}
    if service in ("map", "bridge"):
        depends[SCENARIO_JOB] = {"condition": "service_completed_successfully"}
    if spec.episodic:
        # The episode starts once every stage in this file answers.
        for other in (s for n in names for s in placement.computers[n].services):
            if not SERVICES[other].episodic:
                depends[other] = {"condition": "service_healthy"}
    sim = service == "bridge"
    entry: dict[str, Any] = {
        "image": SIM_IMAGE if sim else IMAGE,
        "build": build_section("sim" if sim else "runtime"),
        "command": service_argv(service, values),
        "environment": {
            "GIVEWAY_VEHICLE": placement.vehicle,
            "GIVEWAY_ZENOH_MODE": "client",
            "GIVEWAY_ZENOH_CONNECT": placement.router_endpoint(name),
            "GIVEWAY_ZENOH_CONFIG": f"{ZENOH_DIR}/{spec.config}",
        },
        "volumes": [f"./zenoh:{ZENOH_DIR}:ro", "scenario:/var/lib/giveway"],
        "depends_on": depends,
        **_networking("" if host_net else _service_address(placement, name, service), host_net=host_net),
    }
    if spec.episodic:
        entry["restart"] = "no"
    else:
        entry["restart"] = "unless-stopped"
        entry["healthcheck"] = _healthcheck(spec.liveliness)
    return entry


def _healthcheck(liveliness: str) -> dict[str, Any]:
    return {
        "test": ["CMD", "python", "-m", "giveway.launcher.health", "--check", liveliness],
        **HEALTH_TIMING,
    }


def _service_address(placement: Placement, computer: str, service: str) -> str:
    """A container address for a service on the one-host vehicle network.

    Every container there needs its own address; they are handed out from the top of
    the subnet, in placement order, so they never collide with the routers' (the
    computers') addresses. On the real vehicle services use host networking instead.
    """
    taken = {c.address for c in placement.computers.values()}
    free = (
        str(a)
        for a in reversed(list(ipaddress.IPv4Network(placement.subnet).hosts()))
        if str(a) not in taken
    )
    for (name, svc), address in zip(
        ((n, s) for n, c in placement.computers.items() for s in c.services), free, strict=False
    ):
        if (name, svc) == (computer, service):
            return address
    raise ValueError(f"{placement.subnet} has no free address left for {service} on {computer}")


HEADER = (
    "# GENERATED from deploy/placement/{placement} by\n"
    "#   giveway up --placement deploy/placement/{placement} \\\n"
    "#     --print-compose > deploy/compose.yaml\n"
    "# Do not edit: tests/unit/test_deploy_compose.py fails when it and the placement differ.\n"
    "# Project name: {project} (COMPOSE_PROJECT_NAME in deploy/.env, or -p {project}).\n"
    "# Images: deploy/Dockerfile; base image GIVEWAY_BASE_IMAGE (default python:3.11-slim).\n"
)


def compose_yaml(
    placement: Placement,
    placement_name: str,
    computer: str | None = None,
    *,
    zenohd: bool = False,
) -> str:
    body = yaml.safe_dump(
        compose_dict(placement, computer, zenohd=zenohd),
        sort_keys=False,
        default_flow_style=False,
        width=120,
    )
    header = HEADER.format(placement=placement_name, project=project_name(placement, computer))
    return header + body
