"""The container health check: exit 0 only while the service's liveliness token is on the bus."""

import subprocess
import sys

from conftest import wait_until

from giveway.launcher.placement import DEPLOY
from giveway.runtime import Node, RuntimeConfig


def _check(endpoint: str, service: str) -> subprocess.CompletedProcess:
    env = {
        "GIVEWAY_ZENOH_CONNECT": endpoint,
        "GIVEWAY_ZENOH_MODE": "client",
        "GIVEWAY_ZENOH_CONFIG": str(DEPLOY / "zenoh" / "client.json5"),
        "PATH": "/usr/bin:/bin",
    }
    return subprocess.run(
        [sys.executable, "-m", "giveway.launcher.health", "--check", service, "--timeout", "1"],
        env=env,
        capture_output=True,
        text=True,
        timeout=30,
    )


def test_health_check_follows_the_liveliness_token(router: str) -> None:
    node = Node("yield_decider", RuntimeConfig(mode="client", connect=[router]))
    try:
        assert wait_until(lambda: _check(router, "yield_decider").returncode == 0, timeout=15)
        missing = _check(router, "fsm")
        assert missing.returncode == 1 and "not alive" in missing.stdout
    finally:
        node.close()
    assert wait_until(lambda: _check(router, "yield_decider").returncode == 1, timeout=15)
