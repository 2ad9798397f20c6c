"""Child processes: start one with its log, wait until it listens, stop a group of them.

``giveway up`` (through the supervisor), the closed loop's pipeline (``giveway.sim.stack``),
the benchmarks and the tests start their processes here: ``python -m giveway.cli ...``
(``giveway_argv``) or any argv, unbuffered, stdout and stderr into one log file, in a
session of its own by default, so that Ctrl-C in a terminal reaches the parent only, which
then stops its children in order (``stop``: SIGTERM, a grace time, SIGKILL). With
``die_with_parent`` the kernel sends the child SIGTERM when the thread that started it
ends (Linux ``PR_SET_PDEATHSIG``): a launcher killed with SIGKILL leaves no orphans.
"""

import ctypes
import ctypes.util
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path

GIVEWAY_CLI = (sys.executable, "-m", "giveway.cli")
PR_SET_PDEATHSIG = 1


def _prctl() -> Callable[..., int] | None:
    """libc's prctl, looked up here: after fork the child must not load anything."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


_PRCTL = _prctl()


def _dies_with(parent: int) -> Callable[[], None]:
    """The child's last step before exec: SIGTERM to it when its parent's thread ends; if the
    parent is gone already (it died between fork and here), the child ends at once."""
    if _PRCTL is None:
        raise OSError("die_with_parent needs Linux (prctl PR_SET_PDEATHSIG)")
    prctl = _PRCTL

    def preexec() -> None:
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:
            os._exit(1)

    return preexec


def exit_with_parent(parent: int) -> None:
    """For a process started some other way (a multiprocessing worker): SIGTERM to it when
    its parent ``parent`` (pid) ends, and exit at once if that one is already gone."""
    _dies_with(parent)()


def giveway_argv(*args: str) -> list[str]:
    """The command line of ``giveway ARGS...`` run by this Python."""
    return [*GIVEWAY_CLI, *args]


def child_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """This process's environment, unbuffered output (logs are read while they grow), ``env`` on top."""
    return {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}


def spawn(
    argv: list[str],
    *,
    log: Path | None,
    env: dict[str, str] | None = None,
    append: bool = True,
    cwd: Path | None = None,
    new_session: bool = True,
    die_with_parent: bool = False,
    stdin: int | None = None,
) -> subprocess.Popen:
    """Start ``argv`` with stdout and stderr into ``log`` (appended to, or truncated without
    ``append``); with ``log`` None into a pipe of text lines (``proc.stdout``), for a child
    that says on it when it is ready. ``die_with_parent``: SIGTERM to the child when the
    calling thread ends, the whole process with it (Linux only)."""
    options: dict = {
        "env": child_env(env),
        "cwd": cwd,
        "start_new_session": new_session,
        "stdin": stdin,
        "preexec_fn": _dies_with(os.getpid()) if die_with_parent else None,
    }
    if log is None:
        return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **options)
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a" if append else "w") as out:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, **options)


def free_port() -> int:
    """A TCP port on loopback that nobody listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for_port(
    endpoint: str,
    proc: subprocess.Popen | None = None,
    *,
    timeout: float = 20.0,
    what: str = "process",
) -> None:
    """Until something accepts TCP connections on ``endpoint`` (``tcp/HOST:PORT``); an error
    if ``proc`` (``what``, in the message) exits first or nothing listens within ``timeout`` [s]."""
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"{what} exited with {proc.returncode} before listening on {endpoint}")
        try:
            with socket.create_connection((host, int(port)), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise TimeoutError(f"nothing listens on {endpoint} after {timeout} s")


def stop(procs: Iterable[subprocess.Popen], *, grace: float = 5.0) -> list[subprocess.Popen]:
    """SIGTERM every one still running, wait up to ``grace`` [s] for all of them together,
    SIGKILL what is left; returns the ones that were running, in order."""
    live = [proc for proc in procs if proc.poll() is None]
    for proc in live:
        proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace
    for proc in live:
        try:
            proc.wait(timeout=max(0.05, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return live


def rss_mb(pid: int, field: str = "VmRSS") -> float:
    """[MiB] a process's resident memory (``VmHWM``: its peak), nan if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) / 1024.0
    except FileNotFoundError:
        pass
    return float("nan")
