"""How a service reaches Zenoh: mode, endpoints, vehicle id — from a file, flags or env.

Precedence (later wins): defaults < ``--zenoh FILE`` (JSON5 or YAML, Zenoh's own
config format) < environment (``GIVEWAY_VEHICLE``, ``GIVEWAY_ZENOH_MODE``,
``GIVEWAY_ZENOH_CONNECT``, ``GIVEWAY_ZENOH_LISTEN``, comma-separated endpoints,
``GIVEWAY_CHECK_SOURCES=1``) < flags.
Multicast scouting is off unless asked for: containers and veth links have no multicast.
"""

import json
import os
from pathlib import Path
from typing import Any, Literal

import yaml
import zenoh
from pydantic import BaseModel, ConfigDict, Field


class RuntimeConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    vehicle: str = Field(default="ego", description="[-] vehicle id, the second key-expression chunk")
    mode: Literal["peer", "client", "router"] = Field(default="peer", description="[-] Zenoh session mode")
    listen: list[str] = Field(default_factory=list, description="[-] endpoints to listen on, e.g. tcp/127.0.0.1:7447")
    connect: list[str] = Field(default_factory=list, description="[-] endpoints to connect to")
    multicast_scouting: bool = Field(default=False, description="[-] Zenoh multicast scouting on/off")
    zenoh_file: Path | None = Field(default=None, description="[-] Zenoh config file merged under these settings")
    diagnostics_period: float = Field(default=1.0, gt=0.0, description="[s] between Diagnostics samples")
    check_sources: bool = Field(
        default=False,
        description="[-] take a stream's messages only from the producer the stream registry names"
        " (the envelope's source: a claim unless the routers check identities)",
    )

    @classmethod
    def from_sources(cls, **flags: Any) -> "RuntimeConfig":
        values: dict[str, Any] = {}
        env = os.environ
        if env.get("GIVEWAY_VEHICLE"):
            values["vehicle"] = env["GIVEWAY_VEHICLE"]
        if env.get("GIVEWAY_ZENOH_MODE"):
            values["mode"] = env["GIVEWAY_ZENOH_MODE"]
        for name in ("connect", "listen"):
            raw = env.get(f"GIVEWAY_ZENOH_{name.upper()}")
            if raw:
                values[name] = [e.strip() for e in raw.split(",") if e.strip()]
        if env.get("GIVEWAY_ZENOH_CONFIG"):
            values["zenoh_file"] = env["GIVEWAY_ZENOH_CONFIG"]
        if env.get("GIVEWAY_CHECK_SOURCES"):
            values["check_sources"] = env["GIVEWAY_CHECK_SOURCES"] not in ("0", "false", "no")
        values.update({k: v for k, v in flags.items() if v not in (None, [], ())})
        return cls(**values)


def zenoh_config(cfg: RuntimeConfig) -> zenoh.Config:
    zcfg = _read_config_file(cfg.zenoh_file) if cfg.zenoh_file is not None else zenoh.Config()
    zcfg.insert_json5("mode", json.dumps(cfg.mode))
    zcfg.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_scouting))
    if cfg.listen:
        zcfg.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    if cfg.connect:
        zcfg.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    if cfg.mode == "client" or cfg.connect:
        # Keep retrying instead of failing at once when the router is not up yet.
        zcfg.insert_json5("connect/timeout_ms", "-1")
        zcfg.insert_json5("connect/exit_on_failure", "false")
    # The advanced publishers' caches (latched map streams) need timestamps.
    zcfg.insert_json5("timestamping/enabled", json.dumps({"router": True, "peer": True, "client": True}))
    # Room for a whole large message in the data queue (default: 2 batches of 64 KB; a
    # 100-agent PredictedObjects is 3, a 500-agent one 15): put() then hands it over at
    # once instead of waiting, batch by batch, for the transmit thread to drain the queue
    # (benchmarks/README.md: put p90 of a 940 KB message 10-12 ms -> 5-9 ms). 16 is
    # Zenoh's maximum; batches are allocated only when used.
    zcfg.insert_json5("transport/link/tx/queue/size/data", "16")
    # No shared memory: Zenoh puts every message of 3 KB or more into a 16 MiB pool of the
    # sender's, and each receiver (the router, every subscriber) keeps the pool and a 1.3 MB
    # segment of every sender it got one from mapped until it exits itself, long after the
    # sender has gone (eclipse-zenoh/zenoh#2787, 1.10): the prediction and the decider of an
    # evaluation grew by 17 MB per map, a map service being started per map.
    zcfg.insert_json5("transport/shared_memory/enabled", "false")
    return zcfg


def _read_config_file(path: Path) -> zenoh.Config:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Zenoh config file {path} does not exist")
    if path.suffix in (".yaml", ".yml"):
        data = yaml.safe_load(path.read_text()) or {}
        if not isinstance(data, dict):
            raise ValueError(f"{path}: a Zenoh config must be a mapping")
        return zenoh.Config.from_json5(json.dumps(data))
    return zenoh.Config.from_file(str(path))
