"""Opt-in: bring deploy/compose.yaml up on a Docker engine with the docker SDK, run one episode.

Set GIVEWAY_DOCKER_TESTS=1 on a machine with a Docker engine (it builds the image:
minutes). The SDK has no compose: the containers are created from the generated
compose document in dependency order, which is what the test is about.
"""

import os
import time
from pathlib import Path

import pytest
import yaml

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def _engine_problem() -> str | None:
    if os.environ.get("GIVEWAY_DOCKER_TESTS") != "1":
        return "opt-in: set GIVEWAY_DOCKER_TESTS=1 to build the image and run the compose stack"
    try:
        import docker

        docker.from_env().ping()
    except Exception as exc:  # no engine, no socket, no permission: all mean "cannot run here"
        return f"no reachable Docker engine ({type(exc).__name__}: {exc})"
    return None


pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(_engine_problem() is not None, reason=str(_engine_problem())),
]


def _order(services: dict) -> list[str]:
    done: list[str] = []
    while len(done) < len(services):
        for name, svc in services.items():
            if name not in done and all(d in done for d in svc.get("depends_on", {})):
                done.append(name)
    return done


def test_compose_stack_runs_one_successful_episode() -> None:
    import docker

    client = docker.from_env()
    doc = yaml.safe_load((DEPLOY / "compose.yaml").read_text())
    client.images.build(
        path=str(DEPLOY.parent), dockerfile="deploy/Dockerfile", tag="giveway:0.1.0", rm=True
    )
    for image in {s["image"] for s in doc["services"].values()} - {"giveway:0.1.0"}:
        client.images.pull(image)
    prefix = doc["name"]
    ipam = docker.types.IPAMConfig(
        pool_configs=[
            docker.types.IPAMPool(subnet=doc["networks"]["vehicle"]["ipam"]["config"][0]["subnet"])
        ]
    )
    network = client.networks.create(f"{prefix}-vehicle", driver="bridge", ipam=ipam)
    volume = client.volumes.create(f"{prefix}-scenario")
    containers = {}
    try:
        for name in _order(doc["services"]):
            svc = doc["services"][name]
            for dep, cond in svc.get("depends_on", {}).items():
                _wait(containers[dep], cond["condition"])
            mounts = {}
            for v in svc.get("volumes", []):
                src, dst, *mode = v.split(":")
                src = volume.name if src == "scenario" else str((DEPLOY / src).resolve())
                mounts[src] = {"bind": dst, "mode": mode[0] if mode else "rw"}
            healthcheck = None
            if "healthcheck" in svc:
                h = svc["healthcheck"]
                healthcheck = {
                    "test": h["test"],
                    "interval": 5 * 10**9,
                    "timeout": 4 * 10**9,
                    "retries": h["retries"],
                    "start_period": 30 * 10**9,
                }
            networking = (
                {"network_mode": svc["network_mode"]}
                if "network_mode" in svc
                else {"network": network.name}
            )
            c = client.containers.create(
                svc["image"],
                svc["command"],
                name=f"{prefix}-{name}",
                environment=svc.get("environment"),
                volumes=mounts,
                healthcheck=healthcheck,
                detach=True,
                **networking,
            )
            if "networks" in svc:
                # Static address as compose gives it: reconnect with the placement's address.
                network.disconnect(c)
                network.connect(c, ipv4_address=svc["networks"]["vehicle"]["ipv4_address"])
            c.start()
            containers[name] = c
        bridge = containers["bridge"]
        assert bridge.wait(timeout=900)["StatusCode"] == 0, bridge.logs()[-3000:].decode(
            errors="replace"
        )
        verdict = client.containers.run(
            "giveway:0.1.0",
            entrypoint="cat",
            command="/var/lib/giveway/scenario/verdict.json",
            volumes={volume.name: {"bind": "/var/lib/giveway", "mode": "ro"}},
            remove=True,
        )
        assert b'"success": true' in verdict
    finally:
        for c in containers.values():
            c.remove(force=True)
        network.remove()
        volume.remove(force=True)


def _wait(container, condition: str, timeout: float = 300.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        container.reload()
        state = container.attrs["State"]
        if condition == "service_started" and state["Status"] == "running":
            return
        if condition == "service_completed_successfully" and state["Status"] == "exited":
            assert state["ExitCode"] == 0, container.logs()[-2000:]
            return
        if condition == "service_healthy" and state.get("Health", {}).get("Status") == "healthy":
            return
        time.sleep(1.0)
    raise TimeoutError(f"{container.name} did not reach {condition}")
