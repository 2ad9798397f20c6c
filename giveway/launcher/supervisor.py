"""Supervised processes: start, watch, restart a crashed one with backoff, stop cleanly.

A process that exits while the supervisor is not stopping is restarted after a
delay that starts at ``first_backoff`` and doubles up to ``max_backoff``; the
delay resets once the process has run ``stable_after`` seconds, so a service that
crashes once comes back at once while one that crash-loops does not spin the CPU.
One-shot processes (an episode's bridge) are never restarted. A process that still
exists but no longer answers (``unresponsive``: frozen, its diagnostics silent) is killed
and restarted the same way.

Children die with the supervisor's process (``die_with_parent``): the watcher thread that
restarts them lives until every child is stopped, so none is signalled early by the end
of the thread that started it.
"""

import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from giveway.launcher import processes

Event = Callable[[str, str, dict], None]  # (process name, event, fields)


@dataclass
class Backoff:
    first: float = 0.1
    maximum: float = 5.0
    stable_after: float = 10.0

    def next(self, current: float | None, ran_for: float) -> float:
        if current is None or ran_for >= self.stable_after:
            return self.first
        return min(current * 2.0, self.maximum)


@dataclass
class Child:
    name: str
    argv: list[str]
    env: dict[str, str]  # on top of the launcher's own environment
    log: Path
    oneshot: bool = False
    proc: subprocess.Popen | None = None
    started_at: float = 0.0
    restarts: int = 0
    delay: float | None = None
    restart_at: float | None = None
    returncode: int | None = None
    done: threading.Event = field(default_factory=threading.Event)

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None


class Supervisor:
    def __init__(
        self,
        backoff: Backoff | None = None,
        on_event: Event | None = None,
        poll: float = 0.05,
        *,
        env: dict[str, str] | None = None,
        die_with_parent: bool = True,
    ) -> None:
        self.backoff = backoff or Backoff()
        self.children: dict[str, Child] = {}
        self._on_event = on_event or (lambda *_: None)
        self._poll = poll
        self._env = dict(env or {})  # on top of every child's own
        self._die_with_parent = die_with_parent
        self._lock = threading.Lock()
        self._stopping = threading.Event()  # no more restarts
        self._closed = threading.Event()  # every child stopped: the watcher thread ends
        self._thread = threading.Thread(target=self._watch, name="supervisor", daemon=True)
        self._thread.start()

    def start(
        self,
        name: str,
        argv: list[str],
        *,
        log: Path,
        env: dict[str, str] | None = None,
        oneshot: bool = False,
    ) -> Child:
        with self._lock:
            if name in self.children and self.children[name].running:
                raise ValueError(f"{name} is already running")
            child = Child(name, argv, dict(env or {}), log, oneshot)
            self.children[name] = child
            self._spawn(child)
        return child

    def _spawn(self, child: Child) -> None:
        # A new session per child: Ctrl-C in the terminal reaches the launcher only,
        # which then stops children in order instead of all dying at once.
        child.proc = processes.spawn(
            child.argv, log=child.log, env={**child.env, **self._env}, die_with_parent=self._die_with_parent
        )
        child.started_at = time.monotonic()
        child.restart_at = None
        self._on_event(child.name, "started", {"pid": child.proc.pid, "restarts": child.restarts})

    def _watch(self) -> None:
        while not self._closed.wait(self._poll):
            now = time.monotonic()
            with self._lock:
                if self._stopping.is_set():
                    continue
                for child in self.children.values():
                    if child.proc is None or child.done.is_set():
                        continue
                    if child.restart_at is not None:
                        if now >= child.restart_at:
                            child.restarts += 1
                            self._spawn(child)
                        continue
                    code = child.proc.poll()
                    if code is None:
                        continue
                    child.returncode = code
                    if child.oneshot:
                        child.done.set()
                        self._on_event(child.name, "exited", {"code": code})
                        continue
                    child.delay = self.backoff.next(child.delay, now - child.started_at)
                    child.restart_at = now + child.delay
                    self._on_event(child.name, "crashed", {"code": code, "restart_in": child.delay})

    def unresponsive(self, name: str, why: str) -> bool:
        """``name`` still runs but no longer answers (stopped, hung): kill it, so that it is
        restarted with the same backoff as a crash. False if it is not running, a one-shot,
        or the supervisor is stopping."""
        with self._lock:
            child = self.children.get(name)
            if self._stopping.is_set() or child is None or child.oneshot or not child.running:
                return False
            self._on_event(name, "unresponsive", {"pid": child.proc.pid, "why": why})
            try:
                # SIGKILL: a stopped process cannot act on SIGTERM (it would stay queued)
                os.kill(child.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            return True

    def wait(self, name: str, timeout: float | None = None) -> int | None:
        child = self.children[name]
        child.done.wait(timeout)
        return child.returncode if child.done.is_set() else None

    def stop(self, groups: list[list[str]] | None = None, grace: float = 5.0) -> None:
        """Stop children group by group (e.g. services, then routers): SIGTERM a group, wait
        up to ``grace`` for it, SIGKILL what is left; children in no group go first."""
        self._stopping.set()
        grouped = [n for g in groups or [] for n in g]
        with self._lock:
            rounds = [[n for n in self.children if n not in grouped], *(groups or [])]
            for names in rounds:
                live = [
                    self.children[n]
                    for n in names
                    if n in self.children and self.children[n].running
                ]
                processes.stop([child.proc for child in live], grace=grace)
                for child in live:
                    self._on_event(child.name, "stopped", {"code": child.proc.returncode})
                for name in names:
                    if name in self.children:
                        self.children[name].done.set()
        # Only now: the children this thread restarted would get SIGTERM when it ends.
        self._closed.set()
        self._thread.join(timeout=2.0)
