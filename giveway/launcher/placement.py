"""Placements: which service runs on which computer of the vehicle.

A placement file (deploy/placement/*.yaml) is the one source of truth for a
deployment: ``giveway up`` starts it as processes (optionally one network
namespace per computer) and ``giveway up --print-compose`` turns it into the
compose file, so the two can never drift apart.

Topology: every computer runs one Zenoh router; the services of a computer are
Zenoh clients of their own router; routers connect to each other.
"""

import ipaddress
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from giveway.schemas import KeySpace

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"

# Computer names become parts of network-namespace and interface names (Linux
# caps interface names at 15 characters), of compose service names and of DNS names.
_NAME = re.compile(r"^[a-z][a-z0-9]{0,9}$")

ServiceName = Literal["map", "prediction", "decider", "fsm", "bridge"]


@dataclass(frozen=True)
class ServiceSpec:
    """How one service is started; ``{placeholders}`` are filled per run."""

    argv: tuple[str, ...]  # after ``giveway``
    liveliness: str  # the token name under giveway/<vehicle>/alive/
    episodic: bool = False  # runs once per episode instead of staying up
    config: str = "client.json5"  # Zenoh config under deploy/zenoh/


# The service catalog: the same commands for `giveway up` and for compose.
SERVICES: dict[str, ServiceSpec] = {
    "map": ServiceSpec(("map", "serve", "{map_file}"), "map"),
    "prediction": ServiceSpec(("prediction", "serve"), "prediction"),
    "decider": ServiceSpec(("decider", "serve"), "yield_decider"),
    "fsm": ServiceSpec(("fsm", "serve"), "fsm"),
    "bridge": ServiceSpec(
        (
            "bridge",
            "--scenario",
            "{scenario}",
            "--episode",
            "{episode}",
            "--seed",
            "{seed}",
            "--clock",
            "{clock}",
            "--json",
            "{json}",
        ),
        "sim_bridge",
        episodic=True,
    ),
}

ZENOH_CONFIGS = ("router.json5", "peer.json5", "client.json5")


class PlacementError(ValueError):
    pass


class Computer(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    address: str = Field(description="IPv4 address of the computer on the vehicle network")
    services: list[ServiceName] = Field(min_length=0, description="services this computer runs")

    @field_validator("address")
    @classmethod
    def _ipv4(cls, value: str) -> str:
        ipaddress.IPv4Address(value)
        return value


class Placement(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    vehicle: str = Field(default="ego", description="vehicle id in every key expression")
    zenoh_port: int = Field(
        default=7447, ge=1, le=65535, description="TCP port of every computer's router"
    )
    subnet: str = Field(
        default="10.77.0.0/24", description="private network that holds every computer's address"
    )
    computers: dict[str, Computer] = Field(min_length=1)

    @field_validator("vehicle")
    @classmethod
    def _vehicle(cls, value: str) -> str:
        KeySpace(value)
        return value

    @field_validator("subnet")
    @classmethod
    def _private(cls, value: str) -> str:
        net = ipaddress.IPv4Network(value)
        if not net.is_private:
            raise ValueError(f"{value} is not a private network")
        return value

    @field_validator("computers")
    @classmethod
    def _names(cls, value: dict[str, Computer]) -> dict[str, Computer]:
        for name in value:
            if not _NAME.match(name):
                raise ValueError(
                    f"computer name {name!r} must be 1-10 lowercase letters or digits, "
                    "starting with a letter"
                )
        return value

    @model_validator(mode="after")
    def _consistent(self) -> "Placement":
        net = ipaddress.IPv4Network(self.subnet)
        seen_addr: dict[str, str] = {}
        seen_service: dict[str, str] = {}
        for name, computer in self.computers.items():
            addr = ipaddress.IPv4Address(computer.address)
            if addr not in net or addr in (net.network_address, net.broadcast_address):
                raise ValueError(f"computer {name}: {addr} is not a host address of {self.subnet}")
            if computer.address in seen_addr:
                raise ValueError(
                    f"computers {seen_addr[computer.address]} and {name} share address {addr}"
                )
            seen_addr[computer.address] = name
            for service in computer.services:
                if service in seen_service:
                    raise ValueError(
                        f"service {service} is placed on both {seen_service[service]} and {name}"
                    )
                seen_service[service] = name
        missing = sorted(set(SERVICES) - set(seen_service))
        if missing:
            raise ValueError(f"services placed nowhere: {', '.join(missing)}")
        return self

    # -- derived topology ----------------------------------------------------------
    def computer_of(self, service: str) -> str:
        for name, computer in self.computers.items():
            if service in computer.services:
                return name
        raise KeyError(service)

    def router_endpoint(self, computer: str) -> str:
        return f"tcp/{self.computers[computer].address}:{self.zenoh_port}"

    def peers_of(self, computer: str) -> list[str]:
        """The other computers whose routers this computer's router connects to (full mesh)."""
        return [name for name in self.computers if name != computer]

    def summary(self) -> dict[str, list[str]]:
        return {name: list(c.services) for name, c in self.computers.items()}


def load_placement(path: str | Path) -> Placement:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise PlacementError(f"placement file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise PlacementError(f"placement file {path} is not valid YAML: {exc}") from None
    try:
        return Placement.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or '<root>'}: {e['msg']}" for e in exc.errors()
        )
        raise PlacementError(f"{path}: {problems}") from None


def service_argv(service: str, values: dict[str, str]) -> list[str]:
    """The ``giveway ...`` arguments of a service with its placeholders filled."""
    try:
        return [part.format(**values) for part in SERVICES[service].argv]
    except KeyError as exc:
        raise PlacementError(f"service {service} needs a value for {exc}") from None
