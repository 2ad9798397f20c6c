"""One launch of a placement, and what it leaves behind: ``giveway down``.

A launch is named by its placement file (and ``--name``): its tag (``gw`` and 6 hex digits)
prefixes its network namespaces and marks every process it starts (the environment
variable ``GIVEWAY_LAUNCH=<tag>``, inherited by their own children), so that whatever a
crashed launch left can be found again without its launcher: the processes by that
mark, the namespaces by that prefix. A record (``<runtime dir>/<tag>.json``) names the
launcher and its watchdog.

The watchdog is a small process the launcher starts in a session of its own and whose
stdin is a pipe from the launcher. When the launcher ends without saying ``exit`` on it
(SIGKILL, a crash), the watchdog reads end-of-file and cleans up: SIGTERM to every marked
process, SIGKILL after a grace time, the namespaces deleted, the record removed. Its
children also get SIGTERM from the kernel (giveway.launcher.processes, die_with_parent).
A new launch of the same placement reclaims what a dead one left, and refuses to start
while one is still running. ``giveway down --placement FILE`` stops a running launch
(SIGTERM to its launcher, which stops its children in order) and removes what is left.
"""

import argparse
import hashlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from giveway.runtime.log import Logger

MARK = "GIVEWAY_LAUNCH"
GRACE_S = 3.0  # [s] between SIGTERM and SIGKILL when cleaning up


def tag_of(placement: str | Path, name: str = "") -> str:
    """The launch's tag: the same placement file (and name) always gives the same."""
    key = f"{Path(placement).resolve()}|{name}"
    return "gw" + hashlib.sha256(key.encode()).hexdigest()[:6]


def runtime_dir() -> Path:
    for base in (Path("/run") if os.geteuid() == 0 else None, os.environ.get("XDG_RUNTIME_DIR")):
        if base and Path(base).is_dir() and os.access(base, os.W_OK):
            return Path(base) / "giveway"
    return Path(tempfile.gettempdir()) / f"giveway-{os.getuid()}"


def record_path(tag: str) -> Path:
    return runtime_dir() / f"{tag}.json"


# -- processes ----------------------------------------------------------------------
def start_time(pid: int) -> int | None:
    """The process's start (clock ticks since boot), None if it is gone or a zombie: with
    the pid, it names one process even after pids are reused."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    fields = stat.rsplit(")", 1)[1].split()
    if fields[0] in ("Z", "X"):
        return None
    return int(fields[19])


@dataclass(frozen=True)
class Proc:
    pid: int
    start: int

    @classmethod
    def of(cls, pid: int) -> "Proc | None":
        start = start_time(pid)
        return None if start is None else cls(pid, start)

    @property
    def alive(self) -> bool:
        return start_time(self.pid) == self.start


def marked(tag: str) -> list[Proc]:
    """Every live process carrying this launch's mark (not this one)."""
    needle = f"{MARK}={tag}".encode()
    found = []
    for entry in _pids():
        if entry == os.getpid():
            continue
        try:
            environ = Path(f"/proc/{entry}/environ").read_bytes()
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
        if needle in environ.split(b"\0"):
            proc = Proc.of(entry)
            if proc is not None:
                found.append(proc)
    return found


def _pids() -> Iterator[int]:
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            yield int(entry)


def terminate(procs: list[Proc], grace: float = GRACE_S) -> list[Proc]:
    """SIGTERM, then SIGKILL after ``grace`` [s] to what is left; returns those signalled."""
    procs = [p for p in procs if p.alive]
    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 2.0)):
        for p in procs:
            if p.alive:
                try:
                    os.kill(p.pid, sig)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + wait
        while any(p.alive for p in procs) and time.monotonic() < deadline:
            time.sleep(0.05)
        if not any(p.alive for p in procs):
            break
    return procs


# -- namespaces ---------------------------------------------------------------------
def namespaces(tag: str) -> list[str]:
    try:
        listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    except FileNotFoundError:
        return []
    names = [line.split()[0] for line in listed.splitlines() if line.strip()]
    return [n for n in names if n.startswith(tag)]


def delete_namespaces(tag: str) -> list[str]:
    gone = namespaces(tag)
    for ns in gone:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)
    return gone


# -- the record -------------------------------------------------------------------
def read_record(tag: str) -> dict | None:
    try:
        return json.loads(record_path(tag).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def write_record(tag: str, record: dict) -> None:
    path = record_path(tag)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(path)


def remove_record(tag: str, launcher: int | None = None) -> None:
    """The record, unless it names a launcher other than ``launcher``."""
    record = read_record(tag)
    if record is None or launcher is None or record.get("launcher", {}).get("pid") == launcher:
        record_path(tag).unlink(missing_ok=True)


def _recorded(record: dict | None, role: str) -> Proc | None:
    entry = (record or {}).get(role)
    if not entry:
        return None
    proc = Proc(int(entry["pid"]), int(entry["start"]))
    return proc if proc.alive else None


class AlreadyRunning(RuntimeError):
    pass


def running_launcher(tag: str) -> Proc | None:
    """The launcher of this tag if it still runs."""
    return _recorded(read_record(tag), "launcher")


def clean(tag: str, *, grace: float = GRACE_S) -> dict[str, list]:
    """Remove what a launch that is no more left: its marked processes, namespaces, record."""
    # a watchdog still at work finishes first (it may be removing the same things)
    watchdog = _recorded(read_record(tag), "watchdog")
    deadline = time.monotonic() + 2 * grace + 5.0
    while watchdog is not None and watchdog.alive and time.monotonic() < deadline:
        time.sleep(0.05)
    stopped = terminate(marked(tag), grace)
    removed = delete_namespaces(tag)
    record_path(tag).unlink(missing_ok=True)
    return {"processes": [p.pid for p in stopped], "namespaces": removed}


# -- the watchdog -------------------------------------------------------------------
def start_watchdog(tag: str, log: Path) -> tuple["subprocess.Popen", int]:
    """The watchdog of this launch; returns it and the pipe's write end (keep it open; write
    ``exit`` on it when the launch ended cleanly)."""
    read_end, write_end = os.pipe()
    env = {**{k: v for k, v in os.environ.items() if k != MARK}, "PYTHONUNBUFFERED": "1"}
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "giveway.launcher.instance", "--watch", tag, "--parent", str(os.getpid())],
            stdin=read_end,
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,  # Ctrl-C and a killed process group leave it running
        )
    os.close(read_end)
    return proc, write_end


def watch(tag: str, parent: int) -> int:
    log = Logger("watchdog")
    said = sys.stdin.buffer.read()  # until the launcher closes its end or dies
    if said.strip() == b"exit":
        return 0
    log.warning("launcher_gone", tag=tag, launcher=parent)
    done = clean_after(tag, parent)
    log.info("cleaned", tag=tag, processes=len(done["processes"]), namespaces=",".join(done["namespaces"]))
    return 0


def clean_after(tag: str, launcher: int) -> dict[str, list]:
    stopped = terminate(marked(tag))
    removed = delete_namespaces(tag)
    remove_record(tag, launcher)
    return {"processes": [p.pid for p in stopped], "namespaces": removed}


# -- giveway down -------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    from giveway.launcher.launch import DEFAULT_PLACEMENT

    parser.add_argument("--placement", default=str(DEFAULT_PLACEMENT), help="the placement YAML it was started with")
    parser.add_argument("--name", default="", help="the --name it was started with, if any")
    parser.add_argument(
        "--timeout", type=float, default=30.0, help="[s] for a running launcher to stop its processes"
    )


def run(args: argparse.Namespace) -> int:
    log = Logger("down")
    tag = tag_of(args.placement, args.name)
    launcher = running_launcher(tag)
    if launcher is not None:
        log.info("stopping", launcher=launcher.pid)
        os.kill(launcher.pid, signal.SIGTERM)
        deadline = time.monotonic() + args.timeout
        while launcher.alive and time.monotonic() < deadline:
            time.sleep(0.1)
        if launcher.alive:
            log.warning("launcher_kept_running", launcher=launcher.pid, after_s=args.timeout)
            terminate([launcher])
    done = clean(tag)
    log.info(
        "down",
        placement=args.placement,
        tag=tag,
        processes=len(done["processes"]),
        namespaces=",".join(done["namespaces"]) or "none",
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m giveway.launcher.instance")
    parser.add_argument("--watch", metavar="TAG", required=True)
    parser.add_argument("--parent", type=int, required=True)
    args = parser.parse_args(argv)
    return watch(args.watch, args.parent)


if __name__ == "__main__":
    sys.exit(main())
