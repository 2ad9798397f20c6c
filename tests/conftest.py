"""Fixtures for tests over real Zenoh between real processes on loopback."""

import base64
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from giveway.launcher.processes import free_port, giveway_argv, spawn, stop, wait_for_port

REPO = Path(__file__).resolve().parents[1]


class Processes:
    """Starts ``python -m giveway.cli ...`` (or any argv) and kills what is left at teardown."""

    def __init__(self, logdir: Path) -> None:
        self.logdir = logdir
        self.procs: list[tuple[subprocess.Popen, Path]] = []

    def giveway(self, *args: str, name: str | None = None, env: dict[str, str] | None = None) -> subprocess.Popen:
        return self.start(giveway_argv(*args), name=name or args[0], env=env)

    def start(self, argv: list[str], *, name: str, env: dict[str, str] | None = None) -> subprocess.Popen:
        log = self.logdir / f"{name}-{len(self.procs)}.log"
        proc = spawn(argv, log=log, env=env, append=False, cwd=REPO, new_session=False)
        self.procs.append((proc, log))
        return proc

    def log_of(self, proc: subprocess.Popen) -> str:
        for p, log in self.procs:
            if p is proc:
                return log.read_text()
        raise KeyError("not started here")

    def stop_all(self) -> None:
        stop([proc for proc, _ in self.procs])


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[Processes]:
    procs = Processes(tmp_path)
    yield procs
    procs.stop_all()


@pytest.fixture
def router(processes: Processes) -> str:
    """Endpoint of a fresh `giveway router` process on a free loopback port."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = processes.giveway("router", "--listen", endpoint, name="router")
    wait_for_port(endpoint, proc, timeout=15.0)
    return endpoint


def wait_until(predicate, timeout: float = 10.0, interval: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


def as_json(value):
    """A msgpack document in JSON's terms: bin as base64 text (JSON Schema's "binary")."""
    if isinstance(value, bytes):
        return base64.b64encode(value).decode()
    if isinstance(value, dict):
        return {k: as_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [as_json(v) for v in value]
    return value
